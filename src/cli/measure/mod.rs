//! `treadgauge measure`: the pipeline over a recorded session, frame by frame, with a table or
//! JSON lines, a closing summary (errors against ground truth where the recording has it),
//! PLY dumps of every stage's cloud and a PNG report. This is the I/O around the pure
//! [`crate::measure`] code.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::config::measure::resolve_measure;
use crate::config::{
    ConfigError, MasterChoice, MeasureOverrides, MeasureSection, Measuring, WrittenConfig,
    load_recipe,
};
use crate::frame::DepthFrame;
use crate::inspect::{Inspector, frame_verdict};
use crate::measure::deproject::{DisparityModel, ProjectorSide};
use crate::measure::segment::RoiShape;
use crate::measure::{Detail, MeasureConfig, MeasureConfigError, Measurement, Measurer, SorMethod};
use crate::recording::{IndexEntry, RecordedFrame, Recording, RecordingError, TRUTH_COLUMNS};
use crate::verdict::{Recipe, Verdict};

mod colour;
mod output;
mod pieces;
mod profile;
mod summary;

use output::{Truth, dump, frame_record, table_header, table_row};
pub use summary::{ErrorStats, MeasureSummary};

/// Options of `treadgauge measure`.
#[derive(Debug, Clone, clap::Args)]
pub struct MeasureOptions {
    /// The recording directory.
    pub recording: PathBuf,
    /// A daemon configuration (or a file holding only `[measure]` and the top-level `recipe`,
    /// `belt_reference` and `calibration`): measure as the daemon would, with its sensor model
    /// (`[measure.disparity]`, used instead of the recording's `[extra.sensor]`), ROI, running
    /// direction, thresholds, taught belt, calibration and recipe. Given on the command line,
    /// --recipe, --calibration, --roi, --sor, --baseline-mm (with --subpixel), --no-snap,
    /// --depth-scale and --depth-offset-mm override the file.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A master file from `treadgauge teach-master`: its correction of the gauge's systematic
    /// edge and thickness offsets is applied to every measurement (overrides the file's
    /// `[measure] master`). A master taught under other sensor facts or another image size is
    /// refused.
    #[arg(long)]
    pub master: Option<PathBuf>,
    /// Recipe TOML (nominal dimensions and grades); without one, no pass/fail is given.
    #[arg(long)]
    pub recipe: Option<PathBuf>,
    /// Calibration file (from `treadgauge calibrate`): its depth camera's intrinsics and
    /// distortion replace the recording's for deprojection.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Region of interest in pixels: `x0,y0,x1,y1` (a rectangle, end exclusive) or a polygon
    /// `x,y;x,y;x,y;…`.
    #[arg(long, value_parser = parse_roi)]
    pub roi: Option<RoiShape>,
    /// One JSON object per frame, one per line, instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Follow the pieces as the daemon does and write one line per piece (JSON with --json)
    /// instead of one per frame: pieces longer than the view are joined from their frames by
    /// the belt's travel (`[belt]` of --config; by default the recording's `belt_mm` column
    /// when it has one, else estimated).
    #[arg(long)]
    pub pieces: bool,
    /// Leave the per-frame and per-stage times out (byte-identical output run to run).
    #[arg(long)]
    pub no_timings: bool,
    /// Write the clouds of every stage of every frame as PLY files into this directory.
    #[arg(long)]
    pub dump: Option<PathBuf>,
    /// Write a PNG report of one frame here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Frame for the report [default: the first valid measurement].
    #[arg(long)]
    pub report_frame: Option<u64>,
    /// Neighbour search of the statistical outlier removal [default: the configuration's, else
    /// grid].
    #[arg(long, value_enum)]
    pub sor: Option<SorMethod>,
    /// Depth sensor baseline, mm, for snapping depth onto disparity levels [default: with
    /// --config its `[measure.disparity]`, else the recording's `[extra.sensor]` when it has
    /// one; without either, no snapping, and a warning].
    #[arg(long, value_parser = crate::cli::values::positive_mm)]
    pub baseline_mm: Option<f64>,
    /// Disparity steps per pixel with --baseline-mm.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..), default_value_t = 8)]
    pub subpixel: u32,
    /// Do not snap depth onto disparity levels even when the recording describes its sensor.
    #[arg(long)]
    pub no_snap: bool,
    /// Depth correction from `check-scale`: reported / true depth [default: the
    /// configuration's, else 1].
    #[arg(long)]
    pub depth_scale: Option<f64>,
    /// Depth correction from `check-scale`: offset, mm [default: the configuration's, else 0].
    #[arg(long, allow_negative_numbers = true)]
    pub depth_offset_mm: Option<f64>,
}

impl MeasureOptions {
    /// The defaults of `measure` for a recording, with an optional sensor baseline.
    pub fn for_recording(recording: &Path, baseline_mm: Option<f64>) -> Self {
        Self {
            recording: recording.to_owned(),
            config: None,
            master: None,
            recipe: None,
            calibration: None,
            roi: None,
            json: false,
            pieces: false,
            no_timings: true,
            dump: None,
            report: None,
            report_frame: None,
            sor: None,
            baseline_mm,
            subpixel: 8,
            no_snap: false,
            depth_scale: None,
            depth_offset_mm: None,
        }
    }
}

fn parse_roi(text: &str) -> Result<RoiShape, String> {
    let numbers = |part: &str| -> Result<Vec<f64>, String> {
        part.split(',')
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("`{v}` is not a number"))
            })
            .collect()
    };
    if text.contains(';') {
        let vertices: Vec<[f64; 2]> = text
            .split(';')
            .filter(|p| !p.trim().is_empty())
            .map(|p| match numbers(p)?.as_slice() {
                [x, y] => Ok([*x, *y]),
                _ => Err(format!("polygon vertex `{p}` is not `x,y`")),
            })
            .collect::<Result<_, _>>()?;
        if vertices.len() < 3 {
            return Err("a polygon needs at least three vertices".into());
        }
        return Ok(RoiShape::Polygon(vertices));
    }
    match numbers(text)?.as_slice() {
        [x0, y0, x1, y1] if x1 > x0 && y1 > y0 && *x0 >= 0.0 && *y0 >= 0.0 => Ok(RoiShape::Rect {
            x0: *x0 as u32,
            y0: *y0 as u32,
            x1: *x1 as u32,
            y1: *y1 as u32,
        }),
        _ => Err("expected x0,y0,x1,y1 with x1 > x0 ≥ 0 and y1 > y0 ≥ 0, or x,y;x,y;x,y".into()),
    }
}

/// What stops `measure`.
#[derive(Debug, thiserror::Error)]
pub enum MeasureError {
    /// The recording cannot be opened.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The configuration, the recipe or a file they name (calibration, taught belt, master)
    /// cannot be used.
    #[error(transparent)]
    Recipe(#[from] ConfigError),
    /// The measuring configuration cannot be used.
    #[error(transparent)]
    Config(#[from] MeasureConfigError),
    /// Writing output failed.
    #[error("{}: {cause}", path.display())]
    Output {
        /// What was being written.
        path: PathBuf,
        cause: std::io::Error,
    },
    /// Some frames could not be read; the others were measured and reported.
    #[error("{failed} of {total} frames could not be read (first: {first})")]
    DamagedFrames {
        /// Frames that failed.
        failed: usize,
        /// Frames in the index.
        total: usize,
        /// The first frame's error.
        first: String,
    },
}

/// Where the sensor model (the disparity model depth is snapped with) came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorOrigin {
    /// `--baseline-mm`.
    CommandLine,
    /// `[measure.disparity]` of `--config`.
    ConfigFile,
    /// The recording's `[extra.sensor]`.
    Recording,
    /// `--no-snap`: none, as asked.
    Disabled,
    /// None known: edges are measured without a sensor model.
    Missing,
}

/// The measuring configuration for a recording without a configuration file: the options
/// plus, unless told otherwise, the sensor's disparity model from the recording's
/// `[extra.sensor]` (no file is loaded: `--calibration` and `--master` are not read here).
pub fn measure_config(recording: &Recording, options: &MeasureOptions) -> MeasureConfig {
    let mut config = MeasureConfig::default();
    command_line(recording, options, None)
        .0
        .apply_to(&mut config);
    config
}

/// What the command line puts over the configuration file's `[measure]` (`file`, when one is
/// given), and where the sensor model in force comes from.
fn command_line(
    recording: &Recording,
    options: &MeasureOptions,
    file: Option<&MeasureSection>,
) -> (MeasureOverrides, SensorOrigin) {
    // Command line, then the configuration file (as the daemon reads it, nothing else), then
    // the recording's own description of its sensor.
    let (disparity, origin) = if options.no_snap {
        (Some(None), SensorOrigin::Disabled)
    } else if let Some(baseline_mm) = options.baseline_mm {
        let model = DisparityModel {
            baseline_mm,
            subpixel_steps: options.subpixel,
            projector: ProjectorSide::Right,
        };
        (Some(Some(model)), SensorOrigin::CommandLine)
    } else if let Some(section) = file {
        let origin = match section.disparity {
            Some(_) => SensorOrigin::ConfigFile,
            None => SensorOrigin::Missing,
        };
        (None, origin)
    } else {
        match sensor_from_manifest(recording) {
            Some(model) => (Some(Some(model)), SensorOrigin::Recording),
            None => (None, SensorOrigin::Missing),
        }
    };
    let overrides = MeasureOverrides {
        calibration: options.calibration.clone(),
        master: options
            .master
            .clone()
            .map_or(MasterChoice::Configured, MasterChoice::Given),
        roi: options.roi.clone(),
        sor_method: options.sor,
        depth_scale: options.depth_scale,
        depth_offset_mm: options.depth_offset_mm,
        disparity,
    };
    (overrides, origin)
}

/// The one-line warning for a pass without a sensor model, naming what lacks one.
pub fn missing_sensor_warning(recording: &Path, file: Option<&Path>) -> String {
    match file {
        Some(file) => format!(
            "treadgauge: warning: {} has no [measure.disparity]: edges are measured without a sensor model",
            file.display()
        ),
        None => format!(
            "treadgauge: warning: {} has no [extra.sensor] and no --config or --baseline-mm was given: edges are measured without a sensor model",
            recording.display()
        ),
    }
}

fn sensor_from_manifest(recording: &Recording) -> Option<DisparityModel> {
    let sensor = recording.manifest().extra.get("sensor")?.as_table()?;
    let baseline_mm = sensor.get("baseline_mm")?.as_float()?;
    let steps = sensor.get("subpixel_steps")?.as_integer()?;
    if steps <= 0 || baseline_mm <= 0.0 {
        return None;
    }
    let projector = match sensor.get("projector_side").and_then(|v| v.as_str()) {
        Some("left") => ProjectorSide::Left,
        _ => ProjectorSide::Right,
    };
    Some(DisparityModel {
        baseline_mm,
        subpixel_steps: steps as u32,
        projector,
    })
}

/// Runs `measure` over a recording, writing lines to `out`.
pub fn run(options: &MeasureOptions, out: &mut dyn Write) -> Result<MeasureSummary, MeasureError> {
    let recording = Recording::open(&options.recording)?;
    let mut session = Session::open(options, &recording)?;
    survey_direction(&mut session.inspector, &recording)?;
    if let Some(dir) = &options.dump {
        std::fs::create_dir_all(dir).map_err(|source| MeasureError::Output {
            path: dir.clone(),
            cause: source,
        })?;
    }
    if !options.json {
        let with_truth = session.truth_columns.iter().all(Option::is_some);
        writeln!(out, "{}", table_header(with_truth)).map_err(stdout_error)?;
    }
    let mut pass = Pass::default();
    let bar = crate::cli::progress::frames_bar(&recording, "measure");
    for item in recording.frames()? {
        bar.inc(1);
        pass.total += 1;
        match item {
            // The table goes to stdout between the bar's redraws, not through it.
            Ok(frame) if options.pieces => bar.suspend(|| session.follow_frame(frame, out))?,
            Ok(frame) => bar.suspend(|| session.measure_frame(frame, &mut pass, out))?,
            Err(err) => {
                pass.summary.damaged += 1;
                eprintln!("treadgauge: skipping a frame: {err}");
                pass.first_damage.get_or_insert(err.to_string());
            }
        }
    }
    if options.pieces {
        session.flush_pieces(out)?;
    }
    pass.finish(options, out)
}

/// Learns (with `running_direction = "auto"`) or checks the belt's running direction from the
/// pieces' motion in the recording before measuring it, as the line does on its first pieces,
/// so that every frame is measured along the belt; says on standard error what it found.
/// Damaged frames are skipped here (the pass reports them).
pub fn survey_direction(
    inspector: &mut Inspector,
    recording: &Recording,
) -> Result<(), MeasureError> {
    for frame in recording.frames()?.flatten() {
        if inspector.survey(&frame.depth) {
            break;
        }
    }
    inspector.end_survey();
    match inspector.take_direction_report() {
        Some(report) if report.configured.is_none() => eprintln!(
            "treadgauge: running direction learnt from the belt's motion ({} pieces): [{:.3}, {:.3}]; lengths are taken along it",
            report.pieces, report.observed[0], report.observed[1]
        ),
        Some(report) if report.disagrees() => eprintln!(
            "treadgauge: warning: the configured running_direction is {:.0}° off the belt's motion [{:.3}, {:.3}] ({} pieces): lengths and widths may be swapped",
            report.off_by_deg, report.observed[0], report.observed[1], report.pieces
        ),
        // Nothing on a still recording: "auto" then takes each piece's longer side as its length
        // (documented), and a clean pass writes nothing to standard error.
        _ => {}
    }
    Ok(())
}

fn stdout_error(source: std::io::Error) -> MeasureError {
    MeasureError::Output {
        path: PathBuf::from("standard output"),
        cause: source,
    }
}

/// The frame `--report` pictures, kept until the end of the pass.
type ReportSource = (DepthFrame, Measurement, Detail, Option<Verdict>);

/// What one pass over the recording gathers.
#[derive(Default)]
struct Pass {
    summary: MeasureSummary,
    reasons: std::collections::BTreeMap<&'static str, usize>,
    report_source: Option<ReportSource>,
    first_damage: Option<String>,
    total: usize,
}

impl Pass {
    fn tally(&mut self, m: &Measurement, verdict: Option<&Verdict>, truth: Option<&Truth>) {
        let summary = &mut self.summary;
        summary.frames += 1;
        summary.times_us.push(m.times.total_us);
        if m.valid {
            summary.valid += 1;
            match verdict {
                Some(v) if v.pass => summary.passed += 1,
                Some(_) => summary.failed += 1,
                None => {}
            }
        } else {
            for name in m.flags.names() {
                *self.reasons.entry(name).or_default() += 1;
            }
        }
        if let Some(t) = truth {
            summary.truth_frames += 1;
            if let (Some(l), Some(w), Some(th)) = (m.length_mm, m.width_mm, m.thickness_mm) {
                summary.length.errors.push(l - t.length_mm);
                summary.width.errors.push(w - t.width_mm);
                summary.thickness.errors.push(th - t.thickness_mm);
            }
        }
    }

    /// The summary, the report and the damage, once every frame is measured.
    fn finish(
        mut self,
        options: &MeasureOptions,
        out: &mut dyn Write,
    ) -> Result<MeasureSummary, MeasureError> {
        self.summary.invalid_reasons = self.reasons.into_iter().collect();
        if !options.json {
            write!(out, "{}", self.summary).map_err(stdout_error)?;
        }
        if let Some(path) = &options.report {
            match &self.report_source {
                Some((depth, m, d, v)) => {
                    crate::render::report::write_report(path, depth, m, d, v.as_ref())?
                }
                None => eprintln!(
                    "treadgauge: no report written: no frame matched (--report-frame, or no valid measurement)"
                ),
            }
        }
        if let Some(first) = self.first_damage {
            return Err(MeasureError::DamagedFrames {
                failed: self.summary.damaged,
                total: self.total,
                first,
            });
        }
        Ok(self.summary)
    }
}

/// The options with what they load: the recipe, the inspection core and the truth columns.
struct Session<'a> {
    options: &'a MeasureOptions,
    recipe: Option<Recipe>,
    /// The daemon's inspection core, so that `measure` and the line give the same measurement
    /// for the same frame; `measure` reports frames, the daemon the pieces it follows.
    inspector: Inspector,
    truth_columns: Vec<Option<usize>>,
    /// The belt's travel is the recording's `belt_mm` (`[belt] encoder = "recording"`).
    recorded_travel: bool,
    /// The recording's colour camera, when it has colour frames.
    colour_camera: Option<crate::measure::colour_edges::ColourCamera>,
    /// The piece's motion, for the colour frames' delay.
    motion: colour::Motion,
}

/// What measuring a recording needs, loaded: the daemon's inspection core configured as the
/// options and the configuration file say, and the recipe.
pub struct Opened {
    /// The inspection core (the daemon's, with `[tracker]` from the file when given).
    pub inspector: Inspector,
    /// The recipe (the command line's, else the file's), when there is one.
    pub recipe: Option<Recipe>,
    /// Where the sensor model came from.
    pub sensor: SensorOrigin,
}

/// What `measure` measures `recording` with: the configuration file's `[measure]`,
/// `belt_reference` and `calibration` (when `file` is given) resolved as the daemon resolves
/// them, with the command line's options over them; and where the sensor model came from.
pub fn resolve_measuring(
    options: &MeasureOptions,
    recording: &Recording,
    file: Option<&WrittenConfig>,
) -> Result<(Measuring, SensorOrigin), ConfigError> {
    let (overrides, sensor) = command_line(recording, options, file.map(|f| &f.keys.measure));
    let measuring = resolve_measure(
        file.map(WrittenConfig::measure_keys),
        recording.intrinsics(),
        &overrides,
    )?;
    Ok((measuring, sensor))
}

/// Loads what `options` name (configuration file, recipe, calibration) and builds the
/// inspection core for `recording`; warns once on standard error when no sensor model is
/// known.
pub fn open_inspector(
    options: &MeasureOptions,
    recording: &Recording,
) -> Result<Opened, MeasureError> {
    let file = options
        .config
        .as_deref()
        .map(WrittenConfig::read)
        .transpose()?;
    let file_recipe = file.as_ref().map(WrittenConfig::recipe).transpose()?;
    let recipe = match &options.recipe {
        Some(path) => Some(load_recipe(path)?),
        None => file_recipe.flatten(),
    };
    let (measuring, sensor) = resolve_measuring(options, recording, file.as_ref())?;
    if sensor == SensorOrigin::Missing {
        eprintln!(
            "{}",
            missing_sensor_warning(&options.recording, options.config.as_deref())
        );
    }
    let tracker = file
        .as_ref()
        .map(WrittenConfig::tracker)
        .transpose()?
        .unwrap_or_default();
    let measurer = Measurer::new(&measuring.intrinsics, measuring.settings)?;
    Ok(Opened {
        inspector: Inspector::new(measurer, tracker, None),
        recipe,
        sensor,
    })
}

impl<'a> Session<'a> {
    fn open(options: &'a MeasureOptions, recording: &Recording) -> Result<Self, MeasureError> {
        let Opened {
            inspector, recipe, ..
        } = open_inspector(options, recording)?;
        let truth_columns = TRUTH_COLUMNS.iter().map(|c| recording.column(c)).collect();
        let recorded_travel = pieces::recorded_travel(options, recording)?;
        let colour_camera = colour::colour_camera(recording, &recording.intrinsics());
        Ok(Self {
            options,
            recipe,
            inspector,
            truth_columns,
            recorded_travel,
            colour_camera,
            motion: colour::Motion::default(),
        })
    }

    fn truth(&self, entry: &IndexEntry) -> Option<Truth> {
        match self
            .truth_columns
            .iter()
            .map(|c| entry.meta(*c).and_then(|v| v.parse::<f64>().ok()))
            .collect::<Vec<_>>()
            .as_slice()
        {
            [Some(l), Some(w), Some(t)] => Some(Truth {
                length_mm: *l,
                width_mm: *w,
                thickness_mm: *t,
            }),
            _ => None,
        }
    }

    /// Measures, judges, tallies and writes one frame; dumps its clouds and keeps it for the
    /// report where asked.
    fn measure_frame(
        &mut self,
        frame: RecordedFrame,
        pass: &mut Pass,
        out: &mut dyn Write,
    ) -> Result<(), MeasureError> {
        let options = self.options;
        let truth = self.truth(&frame.entry);
        let want_detail =
            options.dump.is_some() || (options.report.is_some() && pass.report_source.is_none());
        let mut colour_outcome = None;
        let (m, detail) = if want_detail {
            let (m, d) = self.inspector.measure_detailed(&frame.depth);
            (m, Some(d))
        } else if let (Some(camera), Some(image)) = (&self.colour_camera, &frame.color) {
            let view = crate::measure::colour_edges::ColourView {
                frame: image,
                camera,
                moved_mm: self.motion.moved_mm(&frame.entry),
            };
            let (m, outcome) = self
                .inspector
                .measure_with_colour(&frame.depth, Some(&view));
            colour_outcome = outcome;
            (m, None)
        } else {
            (self.inspector.measure(&frame.depth), None)
        };
        self.motion.follow(&m, frame.entry.timestamp_us);
        // A profiled tread is judged on its profile (base length and width, largest thickness,
        // stations, ends); a slab as always.
        let profiled = self.recipe.as_ref().and_then(|r| {
            r.profile.as_ref().map(|spec| {
                profile::measure_frame_profile(self.inspector.measurer(), &frame.depth, &m, r, spec)
            })
        });
        let verdict = match &profiled {
            Some(outcome) => Some(outcome.verdict),
            None => self.recipe.as_ref().and_then(|r| frame_verdict(&m, r)),
        };
        pass.tally(&m, verdict.as_ref(), truth.as_ref());
        let line = if options.json {
            let mut record = frame_record(&frame.entry, &m, verdict, truth, options.no_timings);
            if let Some(outcome) = profiled {
                record = record.with_profile(outcome);
            }
            match &colour_outcome {
                None => serde_json::to_string(&record),
                Some(outcome) => serde_json::to_value(&record).and_then(|mut v| {
                    if let Some(map) = v.as_object_mut() {
                        map.insert(
                            "colour".into(),
                            output::colour_record(outcome, options.no_timings),
                        );
                    }
                    serde_json::to_string(&v)
                }),
            }
            .map_err(|e| stdout_error(std::io::Error::other(e)))?
        } else {
            table_row(
                frame.entry.index,
                frame.entry.timestamp_us,
                &m,
                verdict.as_ref(),
                truth.as_ref(),
                options.no_timings,
            )
        };
        writeln!(out, "{line}").map_err(stdout_error)?;
        if let (Some(dir), Some(d)) = (&options.dump, &detail) {
            dump(dir, frame.entry.index, d)?;
        }
        if options.report.is_some() && pass.report_source.is_none() {
            let chosen = match options.report_frame {
                Some(k) => k == frame.entry.index,
                None => m.valid,
            };
            if chosen && let Some(d) = detail {
                pass.report_source = Some((frame.depth, m, d, verdict));
            }
        }
        Ok(())
    }
}
