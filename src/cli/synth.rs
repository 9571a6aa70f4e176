//! `treadgauge synth`: the command line of the synthetic camera. The options convert into the
//! library's plain [`SynthOptions`], whose defaults ([`defaults`]) the attributes here show;
//! the false-colour preview of one frame (`--preview`) is written here, as the frames go by.

use std::path::PathBuf;

use crate::camera::Mode;
use crate::recording::PngCompression;
use crate::synth::colour::{ColourOptions, ColourResolution};
use crate::synth::{
    FrameWritten, ImageSide, ProjectorSide, SensorKind, SynthError, SynthOptions, defaults,
};

/// The options of `treadgauge synth`; they convert into [`SynthOptions`].
#[derive(Debug, Clone, clap::Args)]
pub struct SynthArgs {
    /// Directory to write the recording into (created if missing).
    pub out: PathBuf,
    /// Depth mode.
    #[arg(long, value_enum, default_value_t = defaults::MODE)]
    pub mode: Mode,
    /// Frames to write [default: 10 for a static scene; for --conveyor, until the last piece has left the view].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub frames: Option<u32>,
    /// Frame rate; sets the timestamps (and the belt travel between frames).
    #[arg(long, value_parser = crate::cli::values::positive_rate, default_value_t = defaults::FPS)]
    pub fps: f64,
    /// Seed of every random choice (scene layout, sensor noise); one seed, one recording.
    #[arg(long, default_value_t = defaults::SEED, value_parser = clap::value_parser!(u64).range(0..=i64::MAX as u64))]
    pub seed: u64,

    /// Perpendicular distance from the camera to the belt, mm.
    #[arg(long, value_parser = crate::cli::values::positive_mm, default_value_t = defaults::DISTANCE_MM)]
    pub distance_mm: f64,
    /// Camera tilt about its x axis (image rows), degrees.
    #[arg(long, default_value_t = defaults::TILT_X_DEG, allow_negative_numbers = true)]
    pub tilt_x_deg: f64,
    /// Camera tilt about its y axis (image columns), degrees.
    #[arg(long, default_value_t = defaults::TILT_Y_DEG, allow_negative_numbers = true)]
    pub tilt_y_deg: f64,
    /// Turn of the belt's running direction from the image x axis, degrees (a camera mounted
    /// 5–10° turned avoids edges parallel to the pixel grid).
    #[arg(long, default_value_t = defaults::CAMERA_YAW_DEG, allow_negative_numbers = true)]
    pub camera_yaw_deg: f64,
    /// Horizontal field of view of the depth camera, degrees; sets the focal length.
    #[arg(long, value_parser = crate::cli::values::field_of_view_deg, default_value_t = defaults::HFOV_DEG)]
    pub hfov_deg: f64,

    /// Piece length (along the belt at zero yaw), mm.
    #[arg(long, value_parser = crate::cli::values::positive_mm, default_value_t = defaults::LENGTH_MM)]
    pub length_mm: f64,
    /// Piece width, mm.
    #[arg(long, value_parser = crate::cli::values::positive_mm, default_value_t = defaults::WIDTH_MM)]
    pub width_mm: f64,
    /// Piece thickness, mm.
    #[arg(long, value_parser = crate::cli::values::positive_mm, default_value_t = defaults::THICKNESS_MM)]
    pub thickness_mm: f64,
    /// Piece turn from the belt's running direction, degrees.
    #[arg(long, default_value_t = defaults::YAW_DEG, allow_negative_numbers = true)]
    pub yaw_deg: f64,
    /// Static scene: the first piece's centre along the belt from the view centre, mm.
    #[arg(long, default_value_t = defaults::ALONG_MM, allow_negative_numbers = true)]
    pub along_mm: f64,
    /// The (first) piece's centre across the belt from the view centre, mm.
    #[arg(long, default_value_t = defaults::ACROSS_MM, allow_negative_numbers = true)]
    pub across_mm: f64,
    /// Number of pieces: in a static scene, extra pieces are placed at random free spots; on
    /// the conveyor, the length of the sequence.
    #[arg(long, default_value_t = defaults::PIECES)]
    pub pieces: u32,
    /// Crumbs of debris scattered on the belt (3–9 mm, 1–4 mm high).
    #[arg(long, default_value_t = defaults::DEBRIS)]
    pub debris: u32,

    /// Conveyor mode: the belt moves and carries the pieces through the view one after another.
    #[arg(long)]
    pub conveyor: bool,
    /// Conveyor: belt speed, mm/s.
    #[arg(long, default_value_t = defaults::SPEED_MM_S)]
    pub speed_mm_s: f64,
    /// Conveyor: free belt between consecutive pieces, mm.
    #[arg(long, default_value_t = defaults::GAP_MM)]
    pub gap_mm: f64,
    /// Conveyor: cut-to-cut size variation, standard deviation as a fraction of each dimension.
    #[arg(long, default_value_t = defaults::SIZE_SIGMA)]
    pub size_sigma: f64,
    /// Conveyor: largest random turn of a piece, degrees (uniform ±).
    #[arg(long, default_value_t = defaults::YAW_JITTER_DEG)]
    pub yaw_jitter_deg: f64,
    /// Conveyor: largest random offset of a piece across the belt, mm (uniform ±).
    #[arg(long, default_value_t = defaults::ACROSS_JITTER_MM)]
    pub across_jitter_mm: f64,
    /// Conveyor: every n-th piece is made out of tolerance (too long, thin, narrow, thick in
    /// turn); 0 for none.
    #[arg(long, default_value_t = defaults::REJECT_EVERY)]
    pub reject_every: u32,
    /// Conveyor: the belt's speed ripple and jitter, and its travel written.
    #[command(flatten)]
    pub belt: BeltMotionArgs,

    /// IR projector to IR camera distance, mm.
    #[arg(long, value_parser = crate::cli::values::positive_mm, default_value_t = defaults::BASELINE_MM)]
    pub baseline_mm: f64,
    /// Side of the IR camera the projector is on (decides the shadow's side).
    #[arg(long, value_enum, default_value_t = defaults::PROJECTOR)]
    pub projector: ProjectorSide,
    /// Standard deviation of the disparity noise, pixels.
    #[arg(long, default_value_t = defaults::DISPARITY_NOISE_PX)]
    pub disparity_noise_px: f64,
    /// Disparity quantisation steps per pixel (8 = 1/8 pixel); 0 turns quantisation off.
    #[arg(long, default_value_t = defaults::SUBPIXEL)]
    pub subpixel: u32,
    /// Millimetres per depth count: 1 (whole mm) or 0.1 (100 µm mode).
    #[arg(long, default_value_t = defaults::UNIT_MM)]
    pub unit_mm: f64,
    /// Share of pixels lost at random.
    #[arg(long, default_value_t = defaults::DROPOUT)]
    pub dropout: f64,
    /// Probability that a pixel on a depth edge becomes a hole.
    #[arg(long, default_value_t = defaults::EDGE_HOLE)]
    pub edge_hole: f64,
    /// Probability that a surviving edge pixel reports a mixed (flying) depth.
    #[arg(long, default_value_t = defaults::EDGE_MIX)]
    pub edge_mix: f64,
    /// No projector shadow.
    #[arg(long)]
    pub no_shadow: bool,
    /// A perfect sensor: no noise, no quantisation, no artefacts (only the unit's rounding).
    #[arg(long)]
    pub ideal: bool,
    /// From this frame on the camera is tilted by a further --tilt-change-deg about its x axis
    /// (a bumped camera, for drift tests).
    #[arg(long)]
    pub tilt_change_frame: Option<u32>,
    /// The extra tilt from --tilt-change-frame on, degrees.
    #[arg(long, default_value_t = defaults::TILT_CHANGE_DEG, allow_negative_numbers = true)]
    pub tilt_change_deg: f64,
    /// Lens distortion of the depth camera, `k1,k2,p1,p2,k3` (OpenCV's model): pixels are cast
    /// through the distorted lens and the manifest records the coefficients.
    #[arg(long, value_parser = parse_distortion, allow_hyphen_values = true)]
    pub distortion: Option<[f64; 5]>,
    /// Scale error of the reported depth (1.01: every depth 1 % long), as a miscalibrated sensor.
    #[arg(long, default_value_t = defaults::DEPTH_SCALE)]
    pub depth_scale: f64,
    /// The depth sensor: `rules` (artefacts by rule, the default) or `speckle` (depth by
    /// block matching a projected dot pattern; --disparity-noise-px, --dropout, --edge-hole
    /// and --edge-mix do not apply, its artefacts emerge).
    #[arg(long = "sensor", value_enum, default_value_t = defaults::SENSOR)]
    pub sensor_kind: SensorKind,
    /// Speckle: matching window side, pixels (odd, 3–31).
    #[arg(long, default_value_t = defaults::WINDOW)]
    pub window: u32,
    /// Speckle: share of the projector's light the belt returns.
    #[arg(long, default_value_t = defaults::ALBEDO_BELT)]
    pub albedo_belt: f64,
    /// Speckle: share of the projector's light the rubber returns (black rubber: less than the belt).
    #[arg(long, default_value_t = defaults::ALBEDO_RUBBER)]
    pub albedo_rubber: f64,
    /// Speckle: distance of the plane the reference image was recorded on, mm.
    #[arg(long, default_value_t = defaults::REFERENCE_MM)]
    pub reference_mm: f64,
    /// Speckle: lowest ZNCC score a match may have (lower: fewer holes, more wrong depths).
    #[arg(long, default_value_t = defaults::MIN_SCORE)]
    pub min_score: f64,
    /// Speckle: a match is refused when another shift scores above this share of the best.
    #[arg(long, default_value_t = defaults::UNIQUENESS)]
    pub uniqueness: f64,
    /// Inject a known systematic edge error: render every piece this many pixels (at its top
    /// face's distance) larger on the side --extra-edge-side faces, the truth unchanged (for
    /// testing `teach-master`).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub extra_edge_px: f64,
    /// The image side whose piece edge --extra-edge-px grows: right, left, up or down.
    #[arg(long, value_parser = parse_image_side, default_value = "right")]
    pub extra_edge_side: ImageSide,
    /// Render profiled treads instead of slabs: `passenger` (220 mm base, 140 mm cap 16 mm
    /// thick with a 0.8 mm crown, 3.5 mm wings, 2.5 mm edges, ends skived at 25°); the width
    /// and thickness are the profile's, the length is --length-mm at the base. The truth of
    /// the profile goes into the manifest's pieces.
    #[arg(long, value_enum)]
    pub tread: Option<TreadPreset>,
    /// With --tread: the ends' angles from the belt, `LEAD,TRAIL` degrees (90: square cut).
    #[arg(long, value_parser = parse_skive, requires = "tread")]
    pub skive_deg: Option<[f64; 2]>,

    /// Do not write colour images.
    #[arg(long)]
    pub no_color: bool,
    /// Colour from a camera as hard as a real one (its own lens and pose, LED bar, glints,
    /// moving texture, motion blur, noise, JPEG, 0–33 ms behind depth) instead of the plain
    /// registered shading.
    #[arg(long)]
    pub color: bool,
    /// --color: the colour image's size, hd (1280×720) or vga (640×480).
    #[arg(long, value_parser = parse_colour_resolution, default_value = "hd")]
    pub color_resolution: ColourResolution,
    /// --color: render on the depth camera's pixel grid (`registered_to_depth = true`).
    #[arg(long)]
    pub color_registered: bool,
    /// --color: exposure time, ms (the belt smears by speed × exposure).
    #[arg(long, default_value_t = ColourOptions::default().exposure_ms)]
    pub color_exposure_ms: f64,
    /// --color: diffuse reflectance of the belt (the rubber's is 0.045; near it, no contrast).
    #[arg(long, default_value_t = ColourOptions::default().belt_albedo)]
    pub color_belt_albedo: f64,
    /// --color: JPEG quality of the colour stream, 1–100; 0 for none.
    #[arg(long, default_value_t = ColourOptions::default().jpeg_quality)]
    pub color_jpeg_quality: u8,
    /// --color: largest delay of a colour frame after its depth frame, ms.
    #[arg(long, default_value_t = ColourOptions::default().max_delay_ms)]
    pub color_max_delay_ms: f64,
    /// --color: error of the recorded depth→colour rotation, degrees (miscalibration).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub color_miscal_deg: f64,
    /// --color: error of the recorded depth→colour translation, mm (miscalibration).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub color_miscal_mm: f64,
    /// Also write each frame's noise-free depth (exact ray cast, no artefacts) as a 16-bit PNG
    /// under `true_depth/`, named in a `true_depth` column, to score denoising against truth.
    #[arg(long)]
    pub true_depth: bool,
    /// Also write a false-colour PNG preview of one depth frame here.
    #[arg(long)]
    pub preview: Option<PathBuf>,
    /// Frame to preview [default: the first with a whole piece in view].
    #[arg(long)]
    pub preview_frame: Option<u32>,
    /// PNG compression of the recording's images.
    #[arg(long, value_enum, default_value_t = defaults::COMPRESSION)]
    pub compression: PngCompression,
    /// Replace an existing recording in OUT.
    #[arg(long)]
    pub force: bool,
}

/// `synth`'s options of the belt's motion (issue 29's long pieces): they convert into
/// [`crate::synth::conveyor::BeltMotion`].
#[derive(Debug, Clone, clap::Args)]
pub struct BeltMotionArgs {
    /// Conveyor: slow ripple of the belt's speed, a share of it (0.05: ±5 %).
    #[arg(long, default_value_t = 0.0)]
    pub ripple: f64,
    /// Conveyor: period of the ripple, s.
    #[arg(long, default_value_t = crate::synth::conveyor::RIPPLE_PERIOD_S)]
    pub ripple_period_s: f64,
    /// Conveyor: fast jitter of the belt's speed (periods 0.15–0.6 s), a share of it.
    #[arg(long, default_value_t = 0.0)]
    pub speed_jitter: f64,
    /// Conveyor: write each frame's cumulative belt travel, mm, in a `belt_mm` index column
    /// (an encoder's reading).
    #[arg(long)]
    pub belt_mm: bool,
}

impl From<BeltMotionArgs> for crate::synth::conveyor::BeltMotion {
    fn from(args: BeltMotionArgs) -> Self {
        Self {
            ripple: args.ripple,
            ripple_period_s: args.ripple_period_s,
            jitter: args.speed_jitter,
            record_travel: args.belt_mm,
        }
    }
}

impl From<SynthArgs> for SynthOptions {
    fn from(args: SynthArgs) -> Self {
        let SynthArgs {
            out,
            mode,
            frames,
            fps,
            seed,
            distance_mm,
            tilt_x_deg,
            tilt_y_deg,
            camera_yaw_deg,
            hfov_deg,
            length_mm,
            width_mm,
            thickness_mm,
            yaw_deg,
            along_mm,
            across_mm,
            pieces,
            debris,
            conveyor,
            speed_mm_s,
            gap_mm,
            size_sigma,
            yaw_jitter_deg,
            across_jitter_mm,
            reject_every,
            belt,
            baseline_mm,
            projector,
            disparity_noise_px,
            subpixel,
            unit_mm,
            dropout,
            edge_hole,
            edge_mix,
            no_shadow,
            ideal,
            tilt_change_frame,
            tilt_change_deg,
            distortion,
            depth_scale,
            sensor_kind,
            window,
            albedo_belt,
            albedo_rubber,
            reference_mm,
            min_score,
            uniqueness,
            extra_edge_px,
            extra_edge_side,
            tread,
            skive_deg,
            no_color,
            color,
            color_resolution,
            color_registered,
            color_exposure_ms,
            color_belt_albedo,
            color_jpeg_quality,
            color_max_delay_ms,
            color_miscal_deg,
            color_miscal_mm,
            true_depth,
            // The command line's own: see `Preview`.
            preview: _,
            preview_frame: _,
            compression,
            force,
        } = args;
        let options = Self {
            out,
            mode,
            frames,
            fps,
            seed,
            distance_mm,
            tilt_x_deg,
            tilt_y_deg,
            camera_yaw_deg,
            hfov_deg,
            length_mm,
            width_mm,
            thickness_mm,
            yaw_deg,
            along_mm,
            across_mm,
            pieces,
            debris,
            conveyor,
            speed_mm_s,
            gap_mm,
            size_sigma,
            yaw_jitter_deg,
            across_jitter_mm,
            reject_every,
            belt_motion: belt.into(),
            baseline_mm,
            projector,
            disparity_noise_px,
            subpixel,
            unit_mm,
            dropout,
            edge_hole,
            edge_mix,
            no_shadow,
            ideal,
            tilt_change_frame,
            tilt_change_deg,
            distortion,
            depth_scale,
            sensor_kind,
            window,
            albedo_belt,
            albedo_rubber,
            reference_mm,
            min_score,
            uniqueness,
            extra_edge_px,
            extra_edge_side,
            tread: None,
            no_color,
            colour_camera: color.then_some(ColourOptions {
                resolution: color_resolution,
                registered: color_registered,
                exposure_ms: color_exposure_ms,
                belt_albedo: color_belt_albedo,
                jpeg_quality: color_jpeg_quality,
                max_delay_ms: color_max_delay_ms,
                miscal_deg: color_miscal_deg,
                miscal_mm: color_miscal_mm,
                ..ColourOptions::default()
            }),
            true_depth,
            compression,
            force,
        };
        match tread {
            Some(TreadPreset::Passenger) => {
                let mut profile = crate::synth::profiled::TreadProfile::passenger();
                if let Some(skive) = skive_deg {
                    profile.skive_deg = skive;
                }
                options.with_tread(profile)
            }
            None => options,
        }
    }
}

fn parse_colour_resolution(text: &str) -> Result<ColourResolution, String> {
    match text {
        "hd" => Ok(ColourResolution::Hd),
        "vga" => Ok(ColourResolution::Vga),
        other => Err(format!("`{other}`: one of hd, vga")),
    }
}

/// The treads `synth --tread` renders.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TreadPreset {
    /// Issue #28's passenger tread.
    Passenger,
}

fn parse_skive(text: &str) -> Result<[f64; 2], String> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|e| format!("`{v}`: {e}")))
        .collect::<Result<_, _>>()?;
    <[f64; 2]>::try_from(values)
        .map_err(|v| format!("{} values; give two angles: LEAD,TRAIL", v.len()))
}

fn parse_image_side(text: &str) -> Result<ImageSide, String> {
    match text {
        "right" => Ok(ImageSide::Right),
        "left" => Ok(ImageSide::Left),
        "up" => Ok(ImageSide::Up),
        "down" => Ok(ImageSide::Down),
        other => Err(format!("`{other}`: one of right, left, up, down")),
    }
}

fn parse_distortion(text: &str) -> Result<[f64; 5], String> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|e| format!("`{v}`: {e}")))
        .collect::<Result<_, _>>()?;
    <[f64; 5]>::try_from(values)
        .map_err(|v| format!("{} values; distortion is five: k1,k2,p1,p2,k3", v.len()))
}

/// The `--preview` picture: which frame it shows, and where it went once written.
struct Preview {
    /// Where to write it.
    path: PathBuf,
    /// The frame asked for; `None`: the first with a whole piece in view, else the last.
    frame: Option<u32>,
    /// The frame written.
    written: Option<u32>,
}

impl Preview {
    /// Writes the preview of `frame` if it is the one.
    fn offer(&mut self, frame: &FrameWritten<'_>) -> Result<(), SynthError> {
        let wanted = match self.frame {
            Some(k) => k == frame.index,
            None => {
                self.written.is_none() && (frame.whole_piece || frame.index + 1 == frame.frames)
            }
        };
        if wanted {
            crate::render::preview::write_depth_preview(&self.path, frame.depth)?;
            self.written = Some(frame.index);
        }
        Ok(())
    }

    /// At the last frame with no preview written, the frame asked for was not among them: an
    /// error, raised before the recording is finished (as when the library wrote the preview).
    fn check_written(&self, frame: &FrameWritten<'_>) -> Result<(), SynthError> {
        if frame.index + 1 < frame.frames || self.written.is_some() {
            return Ok(());
        }
        Err(SynthError::InvalidOption {
            option: "preview-frame",
            reason: format!(
                "frame {} was not written (only {} frames); no preview at {}",
                self.frame.unwrap_or(0),
                frame.frames,
                self.path.display()
            ),
        })
    }
}

/// Writes the recording (and the preview) and prints what was written.
pub fn run(args: SynthArgs) -> anyhow::Result<()> {
    let mut preview = args.preview.clone().map(|path| Preview {
        path,
        frame: args.preview_frame,
        written: None,
    });
    let bar = crate::cli::progress::bar(0, "synth");
    let summary = crate::synth::generate_watching(&args.into(), &mut |frame| {
        if let Some(preview) = &mut preview {
            preview.offer(frame)?;
        }
        bar.set_length(u64::from(frame.frames));
        bar.set_position(u64::from(frame.index) + 1);
        match &preview {
            Some(preview) => preview.check_written(frame),
            None => Ok(()),
        }
    })?;
    drop(bar);
    println!("{summary}");
    if let Some(Preview {
        path,
        written: Some(frame),
        ..
    }) = &preview
    {
        println!("preview of frame {frame} written to {}", path.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    /// `synth` alone, as the command line holds it.
    #[derive(Parser)]
    struct Synth {
        #[command(flatten)]
        args: SynthArgs,
    }

    /// With no options the command line gives the library's defaults: the attributes above and
    /// [`SynthOptions::default`] cannot drift apart.
    #[test]
    fn no_options_give_the_library_defaults() {
        let parsed = Synth::try_parse_from(["synth", "OUT"]).expect("`synth OUT` parses");
        assert_eq!(
            SynthOptions::from(parsed.args),
            SynthOptions {
                out: PathBuf::from("OUT"),
                ..SynthOptions::default()
            }
        );
    }
}
