//! `treadgauge gauge-study`: a type-1 study of the gauge from a recording of a master piece of
//! known size. Every frame goes through the inspection core as in `measure` (and the daemon);
//! the valid frames' dimensions are the measurements, and on a conveyor recording of the piece
//! passing repeatedly the tracked pieces' fused dimensions give the piece-level
//! repeatability. The statistics are [`crate::capability::gauge`]; the picture
//! [`crate::render::gauge_plot`].

use std::path::PathBuf;

use anyhow::{Context, bail};
use serde::Serialize;

use crate::capability::gauge::{StudyError, Type1, grade1_tolerance_mm, type1_study};
use crate::capability::spc::spec_limits_mm;
use crate::cli::measure::{MeasureOptions, open_inspector};
use crate::inspect::PieceResult;
use crate::measurand::{Measurand, PerMeasurand};
use crate::recording::Recording;
use crate::render::gauge_plot::{PlotSeries, write_gauge_plot};
use crate::verdict::Recipe;

/// Options of `treadgauge gauge-study`.
#[derive(Debug, Clone, clap::Args)]
pub struct GaugeStudyArgs {
    /// The recording of the master (at least 25 frames with a valid measurement).
    pub recording: PathBuf,
    /// The master's true size, `LENGTHxWIDTHxTHICKNESS` in mm (e.g. `200x150x25`).
    #[arg(long, value_parser = parse_master)]
    pub master_mm: MasterSize,
    /// The recipe: its nominal sizes give the tolerance widths T (by default 2 × SW1 = 4 % of
    /// nominal for length and width, 2 × ST1 = 7 % for thickness; see `--tolerance`).
    #[arg(long)]
    pub recipe: PathBuf,
    /// The tolerance width T the indices are against: `grade1` (2 × SW1/ST1 of nominal, the
    /// usual convention for a type-1 study) or `recipe` (the width of the limits pass/fail
    /// uses: the recipe's required grade, or its `lower_mm`/`upper_mm`, which must then both
    /// be given).
    #[arg(long, value_enum, default_value_t = Tolerance::Grade1)]
    pub tolerance: Tolerance,
    /// A daemon configuration (or a `[measure]`-only file), read as `measure --config` reads
    /// it: the study measures as the line does.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A master file from `treadgauge teach-master`: the study then judges the mastered gauge
    /// (overrides the configuration's `[measure] master`).
    #[arg(long)]
    pub master: Option<PathBuf>,
    /// Print the study as one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write a PNG with each dimension's run chart and histogram and the tolerance lines, and
    /// the same picture as SVG beside it (FILE with the extension `.svg`).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Where the study's tolerance width T comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Tolerance {
    /// 2 × the grade-1 band of nominal (SW1 ±2.0 %, ST1 ±3.5 %).
    Grade1,
    /// The width of the recipe's own limits (its required grade, or its absolute limits).
    Recipe,
}

/// A master's size per measurand, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MasterSize(pub PerMeasurand<f64>);

fn parse_master(text: &str) -> Result<MasterSize, String> {
    let parts: Vec<&str> = text.split(['x', 'X']).collect();
    let values: Vec<f64> = parts
        .iter()
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("`{text}` is not LENGTHxWIDTHxTHICKNESS in mm"))?;
    match values.as_slice() {
        [l, w, t] if [l, w, t].iter().all(|v| v.is_finite() && **v > 0.0) => {
            Ok(MasterSize(PerMeasurand::from_array([*l, *w, *t])))
        }
        _ => Err(format!(
            "`{text}` is not LENGTHxWIDTHxTHICKNESS with three positive sizes in mm"
        )),
    }
}

/// One dimension's study with what it was judged against.
#[derive(Debug, Clone, Serialize)]
pub struct DimensionStudy {
    /// The statistics.
    #[serde(flatten)]
    pub study: Type1,
    /// The master's size, mm.
    pub reference_mm: f64,
    /// The tolerance width T, mm.
    pub tolerance_mm: f64,
    /// What T is: `grade 1 (+-2.0 %)`, `grade 2 (+-2.5 %)` or `recipe limits`.
    pub tolerance_from: String,
}

/// The piece-level study of a conveyor recording.
#[derive(Debug, Clone, Serialize)]
pub struct PiecesStudy {
    /// Pieces the tracker reported with fused dimensions.
    pub count: usize,
    /// Why no study was made (too few pieces), when none was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refused: Option<String>,
    /// One per measurand, keyed by its name, when there are enough pieces.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub measurands: Option<PerMeasurand<DimensionStudy>>,
}

/// The whole study, as `--json` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct GaugeStudy {
    /// The frame-level study of each measurand, keyed by its name.
    #[serde(flatten)]
    pub measurands: PerMeasurand<DimensionStudy>,
    /// Piece-level study, when the tracker followed more than one piece.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pieces: Option<PiecesStudy>,
}

/// Each measurand's tolerance width T, mm, and what it is. A one-sided recipe limit has no
/// width: an error naming the recipe file and the measurand.
fn tolerances(
    recipe: &Recipe,
    tolerance: Tolerance,
    recipe_path: &std::path::Path,
) -> anyhow::Result<PerMeasurand<(f64, String)>> {
    let mut widths = PerMeasurand::from_fn(|_| (0.0, String::new()));
    for m in Measurand::ALL {
        let nominal = recipe.spec(m).nominal_mm;
        widths[m] = match tolerance {
            Tolerance::Grade1 => {
                let band = m.scale().grade_tenths_pct()[0];
                let from = format!("grade 1 (+-{}.{} %)", band / 10, band % 10);
                (grade1_tolerance_mm(m, nominal), from)
            }
            Tolerance::Recipe => {
                let limits = spec_limits_mm(recipe, m);
                let width = limits.upper - limits.lower;
                if !width.is_finite() {
                    bail!(
                        "{}: [{}] has only one of lower_mm/upper_mm: a one-sided limit has no \
                         tolerance width for --tolerance recipe (use --tolerance grade1)",
                        recipe_path.display(),
                        m.name()
                    );
                }
                (width, limits.describe())
            }
        };
    }
    Ok(widths)
}

/// Each measurand's study of `values` (one per measurement) against the widths `tolerances`.
fn study(
    values: &[PerMeasurand<f64>],
    master: MasterSize,
    tolerances: &PerMeasurand<(f64, String)>,
) -> Result<PerMeasurand<DimensionStudy>, StudyError> {
    let one = |m: Measurand| -> Result<DimensionStudy, StudyError> {
        let (tolerance_mm, from) = &tolerances[m];
        let column: Vec<f64> = values.iter().map(|v| v[m]).collect();
        Ok(DimensionStudy {
            study: type1_study(&column, master.0[m], *tolerance_mm)?,
            reference_mm: master.0[m],
            tolerance_mm: *tolerance_mm,
            tolerance_from: from.clone(),
        })
    };
    let mut studies = PerMeasurand::from_fn(|_| None);
    for m in Measurand::ALL {
        studies[m] = Some(one(m)?);
    }
    Ok(studies.all().expect("every measurand studied"))
}

fn pieces_study(
    pieces: &[PieceResult],
    master: MasterSize,
    tolerances: &PerMeasurand<(f64, String)>,
) -> PiecesStudy {
    let fused: Vec<PerMeasurand<f64>> = pieces.iter().filter_map(|p| p.piece.fused).collect();
    match study(&fused, master, tolerances) {
        Ok(measurands) => PiecesStudy {
            count: fused.len(),
            refused: None,
            measurands: Some(measurands),
        },
        Err(err) => PiecesStudy {
            count: fused.len(),
            refused: Some(err.to_string().replace("measurements", "pieces")),
            measurands: None,
        },
    }
}

/// What one pass over the recording gives: the valid frames' dimensions and the pieces.
struct Measured {
    frames: Vec<PerMeasurand<f64>>,
    pieces: Vec<PieceResult>,
}

/// Measures the master's recording; also returns the tolerance widths, which are checked
/// before the first frame (a recipe that cannot give them fails at once).
fn measure_master(
    args: &GaugeStudyArgs,
) -> anyhow::Result<(Measured, PerMeasurand<(f64, String)>)> {
    let recording = Recording::open(&args.recording)?;
    let options = MeasureOptions {
        config: args.config.clone(),
        master: args.master.clone(),
        recipe: Some(args.recipe.clone()),
        ..MeasureOptions::for_recording(&args.recording, None)
    };
    let opened = open_inspector(&options, &recording)?;
    let (mut inspector, recipe) = (opened.inspector, opened.recipe);
    let recipe = recipe.context("no recipe")?;
    let tolerances = tolerances(&recipe, args.tolerance, &args.recipe)?;
    let mut measured = Measured {
        frames: Vec::new(),
        pieces: Vec::new(),
    };
    let bar = crate::cli::progress::frames_bar(&recording, "gauge-study");
    for item in recording.frames()? {
        bar.inc(1);
        let frame = match item {
            Ok(frame) => frame,
            Err(err) => {
                bar.suspend(|| eprintln!("treadgauge: skipping a frame: {err}"));
                continue;
            }
        };
        let m = inspector.measure(&frame.depth);
        if let (true, Some(values)) = (m.valid, m.values_mm().all()) {
            measured.frames.push(values);
        }
        let left = inspector.follow(&frame.depth, &m, || Some(recipe.clone()));
        measured.pieces.extend(left);
    }
    measured.pieces.extend(inspector.flush());
    Ok((measured, tolerances))
}

/// Measures the master's recording and makes the study (frame-level; piece-level too when
/// the tracker followed more than one piece). Fewer than 25 valid frames is an error naming
/// the count.
pub fn gauge_study(args: &GaugeStudyArgs) -> anyhow::Result<(GaugeStudy, Vec<PerMeasurand<f64>>)> {
    let (measured, tolerances) = measure_master(args)?;
    let measurands = study(&measured.frames, args.master_mm, &tolerances).with_context(|| {
        format!(
            "{}: {} of its frames hold a valid measurement of the master",
            args.recording.display(),
            measured.frames.len()
        )
    })?;
    let pieces = (measured.pieces.len() > 1)
        .then(|| pieces_study(&measured.pieces, args.master_mm, &tolerances));
    let result = GaugeStudy { measurands, pieces };
    Ok((result, measured.frames))
}

fn table_row(name: &str, d: &DimensionStudy) -> String {
    let s = &d.study;
    format!(
        "{name:<10} {:>4} {:>10.4} {:>8.4} {:>+9.4} {:>7.3} {:>7.2} {:>7.2}  {}",
        s.n,
        s.mean,
        s.s,
        s.bias,
        d.tolerance_mm,
        s.cg,
        s.cgk,
        if s.capable { "yes" } else { "no" }
    )
}

fn print_table(args: &GaugeStudyArgs, result: &GaugeStudy) {
    let master: Vec<String> = args.master_mm.0.values().map(f64::to_string).collect();
    let from: Vec<String> = (result.measurands.iter())
        .map(|(m, d)| format!("{} {}", m.name(), d.tolerance_from))
        .collect();
    let basis = match args.tolerance {
        Tolerance::Grade1 => "2 x the grade-1 band",
        Tolerance::Recipe => "the width of the recipe's limits",
    };
    println!(
        "type-1 gauge study of {}: master {} mm, T = {basis}: {} (capable: Cg and Cgk >= 1.33)",
        args.recording.display(),
        master.join(" x "),
        from.join(", ")
    );
    let header = format!(
        "{:<10} {:>4} {:>10} {:>8} {:>9} {:>7} {:>7} {:>7}  capable",
        "frames", "n", "mean mm", "s mm", "bias mm", "T mm", "Cg", "Cgk"
    );
    println!("{header}");
    for (m, d) in result.measurands.iter() {
        println!("{}", table_row(m.name(), d));
    }
    let Some(pieces) = &result.pieces else {
        return;
    };
    match (&pieces.refused, &pieces.measurands) {
        (Some(reason), _) => println!(
            "pieces: {} tracked; no piece-level study: {reason}",
            pieces.count
        ),
        (None, Some(studies)) => {
            println!("{}", header.replacen("frames", "pieces", 1));
            for (m, d) in studies.iter() {
                println!("{}", table_row(m.name(), d));
            }
        }
        (None, None) => {}
    }
}

fn plot(
    path: &std::path::Path,
    result: &GaugeStudy,
    frames: &[PerMeasurand<f64>],
) -> anyhow::Result<()> {
    let columns = PerMeasurand::from_fn(|m| frames.iter().map(|v| v[m]).collect::<Vec<f64>>());
    let series: Vec<PlotSeries> = result
        .measurands
        .iter()
        .zip(columns.values())
        .map(|((m, d), values)| PlotSeries {
            name: m.name(),
            values,
            reference_mm: d.reference_mm,
            tolerance_mm: d.tolerance_mm,
            mean_mm: d.study.mean,
            title: format!(
                "{}: n {}, mean {:.3}, s {:.4}, bias {:+.3} mm; Cg {:.2}, Cgk {:.2} {}",
                m.name(),
                d.study.n,
                d.study.mean,
                d.study.s,
                d.study.bias,
                d.study.cg,
                d.study.cgk,
                if d.study.capable {
                    "capable"
                } else {
                    "not capable"
                },
            ),
        })
        .collect();
    Ok(write_gauge_plot(path, &series)?)
}

/// Runs the study and prints it (table or JSON), writing the plot where asked.
pub fn run(args: &GaugeStudyArgs) -> anyhow::Result<()> {
    let (result, frames) = gauge_study(args)?;
    if args.json {
        println!("{}", serde_json::to_string(&result)?);
    } else {
        print_table(args, &result);
    }
    if let Some(path) = &args.plot {
        plot(path, &result, &frames)?;
    }
    Ok(())
}
