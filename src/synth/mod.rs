//! The synthetic structured-light camera: an Astra Pro–like sensor looking down at a conveyor.
//! It writes recordings with exact ground truth so that measurement can be tested and
//! benchmarked without hardware. [`scene`] casts rays against the belt and the blocks on it,
//! [`sensor`] forms depth by rule the way the sensor does, [`speckle`] by block matching a
//! projected dot pattern, [`conveyor`] moves pieces through the view,
//! [`colour`] renders the colour camera's frames (a separate UVC camera beside the IR one),
//! [`profiled`] holds profiled treads with skived ends and casts rays against them,
//! [`options`] holds the plain options and their defaults, `manifest` records the scene under
//! `[extra]`, and this module renders frames and writes the recording.

pub mod colour;
mod colour_shading;
pub mod conveyor;
mod manifest;
pub mod options;
pub mod profiled;
pub mod scene;
pub mod sensor;
pub mod speckle;

use std::path::PathBuf;
use std::time::Instant;

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

use crate::frame::{ColorFrame, DepthFrame, FrameSizeError};
use crate::recording::{
    BELT_COLUMN, RecordingError, RecordingWriter, TRUTH_COLUMNS, WriterOptions,
};
use conveyor::{DebrisSpec, Layout, frame_truth};
use scene::BeltPose;

pub use options::{ImageSide, ProjectorSide, SensorKind, SynthOptions, defaults};

/// What can stop `synth`.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// An option value that makes no physical sense.
    #[error("--{option}: {reason}")]
    InvalidOption {
        /// The option's name as on the command line.
        option: &'static str,
        /// What is wrong and what is allowed.
        reason: String,
    },
    /// Writing the recording failed.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The rendered depth image does not fit the camera model.
    #[error(transparent)]
    Frame(#[from] FrameSizeError),
}

/// What `synth` did.
#[derive(Debug, Clone)]
pub struct SynthSummary {
    /// The recording directory.
    pub out: PathBuf,
    /// Frames written.
    pub frames: u32,
    /// Pieces in the scene or sequence.
    pub pieces: usize,
    /// Frames with exactly one whole piece in view (and so with ground truth in the
    /// `true_*_mm` columns; frames with several whole pieces list them in `pieces_whole`).
    pub frames_with_truth: u32,
    /// Time spent rendering, seconds.
    pub render_s: f64,
    /// Total time, seconds.
    pub total_s: f64,
}

/// A frame just written, as [`generate_watching`] shows it to its watcher.
#[derive(Debug, Clone, Copy)]
pub struct FrameWritten<'a> {
    /// The frame's index, from 0.
    pub index: u32,
    /// Frames the recording will have.
    pub frames: u32,
    /// Its depth image.
    pub depth: &'a DepthFrame,
    /// Exactly one whole piece is in view (the frame has ground truth).
    pub whole_piece: bool,
}

/// Mixed into the seed of the colour camera's per-frame RNG.
const COLOUR_SALT: u64 = 0xC010_0C01_0C01_0C01;

pub use crate::recording::COLOR_TIMESTAMP_COLUMN;

/// The column naming a frame's noise-free depth image (`synth --true-depth`).
pub const TRUE_DEPTH_COLUMN: &str = "true_depth";

/// Per-frame metadata columns `synth` writes after the required ones.
/// `true_piece_id` names the piece the truth columns describe; `pieces_visible` and
/// `pieces_whole` list (separated by `;`) the pieces any pixel sees and those wholly in view.
pub const SYNTH_COLUMNS: [&str; 6] = [
    TRUTH_COLUMNS[0],
    TRUTH_COLUMNS[1],
    TRUTH_COLUMNS[2],
    "true_piece_id",
    "pieces_visible",
    "pieces_whole",
];

/// The RNG of frame `index`: independent of every other frame, so any frame can be rendered
/// alone and gives the same pixels as in the full run.
pub fn frame_rng(seed: u64, index: u64) -> ChaCha8Rng {
    let mut z = seed ^ index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ChaCha8Rng::seed_from_u64(z ^ (z >> 31))
}

/// Renders frame `index` of the session the options describe, with its truth; fails only if
/// the sensor model rendered an image of another size than the camera's. Makes the sensor
/// anew; to render many frames, make a [`FrameRenderer`] once.
pub fn render_frame(
    options: &SynthOptions,
    layout: &Layout,
    debris: &[DebrisSpec],
    index: u32,
) -> Result<(sensor::Rendered, conveyor::FrameTruth, DepthFrame), SynthError> {
    FrameRenderer::new(options).render(layout, debris, index)
}

/// Renders the frames of one session: the options and the sensor, made once (the speckle
/// sensor's dot pattern and reference image are a property of the camera, not of a frame).
#[derive(Debug, Clone)]
pub struct FrameRenderer<'a> {
    options: &'a SynthOptions,
    speckle: Option<speckle::SpeckleDevice>,
    colour: Option<colour::ColourCamera>,
}

impl<'a> FrameRenderer<'a> {
    /// The renderer of the session `options` describe; the speckle pattern is drawn from the
    /// session's seed.
    pub fn new(options: &'a SynthOptions) -> Self {
        let speckle = (options.sensor_kind == SensorKind::Speckle && !options.ideal).then(|| {
            speckle::SpeckleDevice::new(options.speckle(), &options.intrinsics(), options.seed)
        });
        let colour = options
            .colour_camera
            .map(|c| colour::ColourCamera::new(c, &options.intrinsics(), options.seed));
        Self {
            options,
            speckle,
            colour,
        }
    }

    /// The colour camera, when the options ask for one (`synth --color`).
    pub fn colour_camera(&self) -> Option<&colour::ColourCamera> {
        self.colour.as_ref()
    }

    /// The colour frame that follows depth frame `index` and its delay after it, µs; `None`
    /// without a colour camera. Its noise has its own RNG, so the depth frame is the same
    /// with or without colour.
    pub fn render_colour(
        &self,
        layout: &Layout,
        debris: &[DebrisSpec],
        index: u32,
    ) -> Option<(ColorFrame, u64)> {
        let camera = self.colour.as_ref()?;
        let mut rng = frame_rng(self.options.seed ^ COLOUR_SALT, u64::from(index));
        let time_s = self.timestamp_us(index) as f64 / 1e6;
        Some(camera.render(layout, debris, &self.options.belt(), time_s, &mut rng))
    }

    /// The scene of frame `index`, as the camera stands then.
    pub fn scene(&self, layout: &Layout, debris: &[DebrisSpec], index: u32) -> scene::Scene {
        let options = self.options;
        let belt = match options.tilt_change_frame {
            // A bumped camera: from this frame on it is tilted further about its x axis.
            Some(k) if index >= k => BeltPose::new(
                options.distance_mm,
                options.tilt_x_deg + options.tilt_change_deg,
                options.tilt_y_deg,
                options.camera_yaw_deg,
            ),
            _ => options.belt(),
        };
        let mut scene = layout.scene_at(&belt, debris, self.timestamp_us(index) as f64 / 1e6);
        if let Some(tread) = &options.tread {
            scene.profile_pieces(tread);
        }
        if options.extra_edge_px != 0.0 {
            let fx = options.intrinsics().fx;
            let toward = options.extra_edge_side.direction();
            for block in &mut scene.blocks {
                if block.kind == scene::BlockKind::Piece {
                    // Pixels at the top face's distance, so the error is one of the image.
                    let top = block.base_center + block.axis_up * block.thickness;
                    let mm = options.extra_edge_px * top.z / fx;
                    *block = block.grown_towards(&toward, mm);
                }
            }
        }
        scene
    }

    fn timestamp_us(&self, index: u32) -> u64 {
        (f64::from(index) * 1e6 / self.options.fps).round() as u64
    }

    /// Renders frame `index` with its truth and its depth frame.
    pub fn render(
        &self,
        layout: &Layout,
        debris: &[DebrisSpec],
        index: u32,
    ) -> Result<(sensor::Rendered, conveyor::FrameTruth, DepthFrame), SynthError> {
        let options = self.options;
        let intrinsics = options.intrinsics();
        let scene = self.scene(layout, debris, index);
        let mut rng = frame_rng(options.seed, u64::from(index));
        let rendered = match &self.speckle {
            Some(device) => speckle::render(&scene, device, &mut rng).rendered,
            None => sensor::render(&scene, &intrinsics, &options.sensor(), &mut rng),
        };
        let truth = frame_truth(&scene, &rendered.block_visible, &intrinsics);
        let depth = DepthFrame::new(
            intrinsics.width,
            intrinsics.height,
            options.unit_mm,
            rendered.depth.clone(),
            u64::from(index),
            self.timestamp_us(index),
        )?;
        Ok((rendered, truth, depth))
    }
}

/// Writes the recording the options describe.
pub fn generate(options: &SynthOptions) -> Result<SynthSummary, SynthError> {
    generate_with_progress(options, &mut |_, _| {})
}

/// [`generate`], telling `on_frame(frames_written, frames_total)` after every frame (the
/// command line's progress bar).
pub fn generate_with_progress(
    options: &SynthOptions,
    on_frame: &mut dyn FnMut(u64, u64),
) -> Result<SynthSummary, SynthError> {
    generate_watching(options, &mut |written| {
        on_frame(u64::from(written.index) + 1, u64::from(written.frames));
        Ok(())
    })
}

/// [`generate`], showing every frame to `watch` once it is written (the command line's
/// preview and progress bar); an error from `watch` stops the writing.
pub fn generate_watching(
    options: &SynthOptions,
    watch: &mut dyn FnMut(&FrameWritten<'_>) -> Result<(), SynthError>,
) -> Result<SynthSummary, SynthError> {
    let started = Instant::now();
    options.validate()?;
    let (layout, debris) = options.layout()?;
    let manifest = options.manifest(&layout, &debris)?;
    let pieces = layout.pieces();
    let writer_options = WriterOptions {
        overwrite: options.force,
        compression: options.compression,
    };
    let mut columns: Vec<&str> = SYNTH_COLUMNS.to_vec();
    if options.colour_camera.is_some() && !options.no_color {
        columns.push(COLOR_TIMESTAMP_COLUMN);
    }
    if options.true_depth {
        columns.push(TRUE_DEPTH_COLUMN);
        let dir = options.out.join("true_depth");
        std::fs::create_dir_all(&dir).map_err(|e| RecordingError::Io {
            path: dir,
            cause: e,
        })?;
    }
    let record_travel = options.conveyor && options.belt_motion.record_travel;
    if record_travel {
        columns.push(BELT_COLUMN);
    }
    let mut writer = RecordingWriter::create(&options.out, &manifest, &columns, writer_options)?;
    let frames = options.frame_count(&layout);
    let renderer = FrameRenderer::new(options);
    let mut render_s = 0.0;
    let mut frames_with_truth = 0;
    for index in 0..frames {
        let render_started = Instant::now();
        let (rendered, truth, depth) = renderer.render(&layout, &debris, index)?;
        render_s += render_started.elapsed().as_secs_f64();
        let whole = match truth.whole.as_slice() {
            [id] => pieces.iter().find(|p| p.id == *id),
            _ => None,
        };
        let mut metadata: Vec<String> = match whole {
            Some(p) => vec![
                format!("{:.4}", p.length_mm),
                format!("{:.4}", p.width_mm),
                format!("{:.4}", p.thickness_mm),
                p.id.to_string(),
            ],
            None => vec![String::new(); 4],
        };
        let id_list = |ids: &[u32]| ids.iter().map(u32::to_string).collect::<Vec<_>>().join(";");
        metadata.push(id_list(&truth.visible));
        metadata.push(id_list(&truth.whole));
        let camera_colour = if options.no_color {
            None
        } else {
            renderer.render_colour(&layout, &debris, index)
        };
        if let Some((_, delay_us)) = &camera_colour {
            metadata.push((depth.timestamp_us() + delay_us).to_string());
        }
        if options.true_depth {
            let rel = format!("true_depth/{index:06}.png");
            let counts: Vec<u16> = rendered
                .true_depth_mm
                .iter()
                .map(|&z| {
                    (f64::from(z) / options.unit_mm)
                        .round()
                        .clamp(0.0, f64::from(u16::MAX)) as u16
                })
                .collect();
            crate::recording::write_depth_png(
                &options.out.join(&rel),
                depth.width(),
                depth.height(),
                &counts,
                writer_options.compression,
            )?;
            metadata.push(rel);
        }
        if record_travel {
            let time_s = depth.timestamp_us() as f64 / 1e6;
            metadata.push(format!("{:.4}", layout.belt_travel_mm(time_s)));
        }
        if whole.is_some() {
            frames_with_truth += 1;
        }
        let color = if options.no_color {
            None
        } else if let Some((frame, _)) = camera_colour {
            Some(frame)
        } else {
            Some(ColorFrame::new(
                depth.width(),
                depth.height(),
                rendered.rgb,
            )?)
        };
        writer.write_frame(&depth, color.as_ref(), &metadata)?;
        watch(&FrameWritten {
            index,
            frames,
            depth: &depth,
            whole_piece: whole.is_some(),
        })?;
    }
    let out = writer.finish()?;
    Ok(SynthSummary {
        out,
        frames,
        pieces: pieces.len(),
        frames_with_truth,
        render_s,
        total_s: started.elapsed().as_secs_f64(),
    })
}

impl std::fmt::Display for SynthSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "wrote {} frames ({} with a whole piece in view, {} pieces) to {} in {:.2} s ({:.1} ms/frame rendering)",
            self.frames,
            self.frames_with_truth,
            self.pieces,
            self.out.display(),
            self.total_s,
            1e3 * self.render_s / f64::from(self.frames.max(1))
        )
    }
}
