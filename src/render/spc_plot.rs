//! The SPC pictures of one dimension, as a person puts them in a report: the individuals /
//! moving-range (I-MR) control chart and the histogram against the grade-1 limits. Axes carry
//! ticks and units (mm); the control lines (UCL, CL, LCL) and the tolerance lines (LSL, USL of
//! grade 1) are drawn and labelled with their values; points beyond the control limits are red.
//! The figures are [`crate::capability::spc`]'s, passed in by the caller (render draws them:
//! it sits above capability in the module graph, and capability names nothing of render's);
//! drawing is plotters' bitmap backend with the 8 × 8 font. Each picture is available as PNG
//! bytes (for the status page) and as files (`treadgauge stats --plot DIR`).

use std::path::{Path, PathBuf};

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::capability::spc::IndividualsChart;
use crate::render::font_backend::{Area, DrawResult, area, encode_png};

/// The I-MR chart's lines and the points beyond them ([`IndividualsChart`]'s fields, mm).
#[derive(Debug, Clone, Copy)]
pub struct ControlLines<'a> {
    /// Centre line: the mean of the values.
    pub center: f64,
    /// Upper control limit of the individuals.
    pub ucl: f64,
    /// Lower control limit of the individuals.
    pub lcl: f64,
    /// The average moving range.
    pub mr_center: f64,
    /// The moving ranges' upper control limit.
    pub mr_ucl: f64,
    /// Indices of the values beyond UCL/LCL.
    pub beyond: &'a [usize],
    /// Indices `i` whose moving range |x[i] − x[i−1]| is above the MR UCL.
    pub mr_beyond: &'a [usize],
}

impl<'a> ControlLines<'a> {
    /// The lines of `chart`, as drawn.
    pub fn of(chart: &'a IndividualsChart) -> Self {
        Self {
            center: chart.center,
            ucl: chart.ucl,
            lcl: chart.lcl,
            mr_center: chart.mr_center,
            mr_ucl: chart.mr_ucl,
            beyond: &chart.beyond,
            mr_beyond: &chart.mr_beyond,
        }
    }
}

/// One dimension's values, limits and figures, as drawn.
#[derive(Debug, Clone, Copy)]
pub struct SpcSeries<'a> {
    /// The dimension's name (`length`, …): the pictures' titles and file names.
    pub dimension: &'a str,
    /// The valid values in production order, mm.
    pub values: &'a [f64],
    /// The lower grade-1 limit (LSL), mm.
    pub lower: f64,
    /// The upper grade-1 limit (USL), mm.
    pub upper: f64,
    /// A second title line: what was selected (recipe, pieces, time span).
    pub subtitle: &'a str,
    /// The control chart's lines, from the same values.
    pub lines: ControlLines<'a>,
    /// The overall (sample) standard deviation of the values, mm: the histogram's normal curve.
    pub sd_overall: f64,
    /// The capability figures in one line (`capability::spc::Capability::summary`).
    pub figures: &'a str,
}

/// The control chart's size in pixels: the I chart above, the MR chart below.
pub const CONTROL_CHART_SIZE: (u32, u32) = (1200, 800);

/// The histogram's size in pixels.
pub const HISTOGRAM_SIZE: (u32, u32) = (1000, 600);

/// Why a picture was not made.
#[derive(Debug, thiserror::Error)]
pub enum SpcPlotError {
    /// A chart needs two values at least (one moving range).
    #[error("{dimension}: {n} valid values, a control chart or histogram needs at least 2")]
    TooFew {
        /// The dimension.
        dimension: String,
        /// The values there were.
        n: usize,
    },
    /// plotters failed, or the PNG could not be encoded.
    #[error("{dimension}: cannot draw the {what}: {message}")]
    Draw {
        /// The dimension.
        dimension: String,
        /// `control chart` or `histogram`.
        what: &'static str,
        /// What failed.
        message: String,
    },
    /// Writing a PNG (or making its directory) failed.
    #[error("{}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

const BACKGROUND: RGBColor = WHITE;
const VALUE: RGBColor = RGBColor(30, 30, 30);
const CONTROL: RGBColor = RGBColor(200, 30, 30);
const CENTER: RGBColor = RGBColor(0, 130, 0);
const TOLERANCE: RGBColor = RGBColor(20, 70, 200);
const BEYOND: RGBColor = RGBColor(230, 0, 0);
const BARS: RGBColor = RGBColor(170, 170, 170);
const GRID: RGBColor = RGBColor(232, 232, 232);

/// Text sizes: plotters' font sizes the 8 × 8 backend draws at 2 and 1 font pixels a glyph pixel.
const TEXT: u32 = 18;
const SMALL: u32 = 9;
/// Room right of the plots for the line labels.
const LABEL_MARGIN: u32 = 220;

/// A horizontal or vertical line across a chart, with its name.
struct Mark {
    at: f64,
    color: RGBColor,
    dashed: bool,
    label: String,
}

fn marks_for(chart: &ControlLines, series: &SpcSeries) -> Vec<Mark> {
    let mark = |at, color, dashed, name: &str| Mark {
        at,
        color,
        dashed,
        label: format!("{name} {at:.3}"),
    };
    vec![
        mark(series.upper, TOLERANCE, false, "USL"),
        mark(chart.ucl, CONTROL, true, "UCL"),
        mark(chart.center, CENTER, false, "CL"),
        mark(chart.lcl, CONTROL, true, "LCL"),
        mark(series.lower, TOLERANCE, false, "LSL"),
    ]
}

/// `lo..hi` widened by a share of its width on both sides (a flat range gets a small width).
fn padded(lo: f64, hi: f64, share: f64) -> std::ops::Range<f64> {
    let pad = ((hi - lo) * share).max(1e-3);
    lo - pad..hi + pad
}

fn span(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    values
        .into_iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
}

fn draw_error(series: &SpcSeries, what: &'static str) -> impl Fn(String) -> SpcPlotError {
    let dimension = series.dimension.to_owned();
    move |message| SpcPlotError::Draw {
        dimension: dimension.clone(),
        what,
        message,
    }
}

/// Labels to the right of a chart at the pixel rows `ys` (each with its colour and text),
/// pushed apart so that none overlaps its neighbour.
fn right_labels(root: &Area, x: i32, mut labels: Vec<(i32, RGBColor, String)>) -> DrawResult {
    labels.sort_by_key(|l| l.0);
    let height = 18;
    let mut next_free = i32::MIN;
    for (y, color, text) in labels {
        let y = (y - height / 2).max(next_free);
        next_free = y + height;
        let style = ("sans-serif", TEXT).into_font().color(&color);
        root.draw(&Text::new(text, (x, y), style))?;
    }
    Ok(())
}

fn horizontal_lines<DB: DrawingBackend>(
    chart: &mut ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    marks: &[Mark],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (x0, x1) = (chart.x_range().start, chart.x_range().end);
    for mark in marks {
        let ends = [(x0, mark.at), (x1, mark.at)];
        if mark.dashed {
            let style = mark.color.stroke_width(2);
            chart.draw_series(DashedLineSeries::new(ends, 10, 6, style))?;
        } else {
            chart.draw_series(LineSeries::new(ends, mark.color.stroke_width(2)))?;
        }
    }
    Ok(())
}

/// The values as a line with a dot at each, the ones in `beyond` red and larger; x runs from 1.
fn points<DB: DrawingBackend>(
    chart: &mut ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    values: &[(f64, f64)],
    beyond: &[usize],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let radius = if values.len() > 200 { 2 } else { 3 };
    chart.draw_series(LineSeries::new(values.iter().copied(), VALUE.mix(0.45)))?;
    chart.draw_series(
        values
            .iter()
            .map(|&p| Circle::new(p, radius, VALUE.filled())),
    )?;
    chart.draw_series(beyond.iter().filter_map(|&i| values.get(i)).flat_map(|&p| {
        [
            Circle::new(p, radius + 3, BEYOND.filled()),
            Circle::new(p, radius + 6, BEYOND.stroke_width(2)),
        ]
    }))?;
    Ok(())
}

fn mesh<DB: DrawingBackend>(
    chart: &mut ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    x_desc: &str,
    y_desc: &str,
    decimals: usize,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_mesh()
        .bold_line_style(GRID)
        .light_line_style(BACKGROUND)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(12)
        .y_labels(8)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.decimals$}"))
        .label_style(("sans-serif", TEXT))
        .axis_desc_style(("sans-serif", TEXT))
        .draw()
}

fn individuals_panel(
    root: &Area,
    panel: &Area,
    series: &SpcSeries,
    chart: &ControlLines,
) -> DrawResult {
    let marks = marks_for(chart, series);
    let (lo, hi) = span(
        series
            .values
            .iter()
            .copied()
            .chain(marks.iter().map(|m| m.at)),
    );
    let n = series.values.len() as f64;
    let mut plot = ChartBuilder::on(panel)
        .margin(10)
        .margin_right(LABEL_MARGIN)
        .x_label_area_size(50)
        .y_label_area_size(150)
        .build_cartesian_2d(0.0..n + 1.0, padded(lo, hi, 0.06))?;
    mesh(
        &mut plot,
        "piece (in production order)",
        &format!("{} / mm", series.dimension),
        3,
    )?;
    horizontal_lines(&mut plot, &marks)?;
    let values: Vec<(f64, f64)> = (1..)
        .map(f64::from)
        .zip(series.values.iter().copied())
        .collect();
    points(&mut plot, &values, chart.beyond)?;
    let label_x = plot.backend_coord(&(n + 1.0, lo)).0 + 8;
    let labels = marks
        .iter()
        .map(|m| (plot.backend_coord(&(0.0, m.at)).1, m.color, m.label.clone()))
        .collect();
    right_labels(root, label_x, labels)
}

fn moving_range_panel(
    root: &Area,
    panel: &Area,
    series: &SpcSeries,
    chart: &ControlLines,
) -> DrawResult {
    let ranges: Vec<(f64, f64)> = series
        .values
        .windows(2)
        .zip(2..)
        .map(|(w, i)| (f64::from(i), (w[1] - w[0]).abs()))
        .collect();
    let top = span(ranges.iter().map(|r| r.1)).1.max(chart.mr_ucl);
    let n = series.values.len() as f64;
    let mut plot = ChartBuilder::on(panel)
        .margin(10)
        .margin_right(LABEL_MARGIN)
        .x_label_area_size(50)
        .y_label_area_size(150)
        .build_cartesian_2d(0.0..n + 1.0, 0.0..(top * 1.12).max(1e-3))?;
    mesh(
        &mut plot,
        "piece (in production order)",
        "moving range / mm",
        3,
    )?;
    let marks = [
        Mark {
            at: chart.mr_ucl,
            color: CONTROL,
            dashed: true,
            label: format!("UCL {:.3}", chart.mr_ucl),
        },
        Mark {
            at: chart.mr_center,
            color: CENTER,
            dashed: false,
            label: format!("MR-bar {:.3}", chart.mr_center),
        },
    ];
    horizontal_lines(&mut plot, &marks)?;
    // The moving range ending at piece i (0-based) is drawn at piece i + 1; `mr_beyond` holds
    // those i, the ranges vector starts at i = 1.
    let beyond: Vec<usize> = chart.mr_beyond.iter().map(|i| i - 1).collect();
    points(&mut plot, &ranges, &beyond)?;
    let label_x = plot.backend_coord(&(n + 1.0, 0.0)).0 + 8;
    let labels = marks
        .iter()
        .map(|m| (plot.backend_coord(&(0.0, m.at)).1, m.color, m.label.clone()))
        .collect();
    right_labels(root, label_x, labels)
}

fn titles(root: &Area, title: &str, lines: &[&str]) -> DrawResult {
    root.draw(&Text::new(
        title.to_owned(),
        (12, 10),
        ("sans-serif", TEXT).into_font().color(&BLACK),
    ))?;
    for (k, line) in lines.iter().enumerate() {
        root.draw(&Text::new(
            (*line).to_owned(),
            (12, 34 + 14 * k as i32),
            ("sans-serif", SMALL).into_font().color(&VALUE),
        ))?;
    }
    Ok(())
}

/// Refuses a series that cannot be drawn: fewer than 2 values, or one not finite.
fn checked(series: &SpcSeries) -> Result<(), SpcPlotError> {
    let finite = series.values.iter().all(|v| v.is_finite());
    if series.values.len() < 2 || !finite {
        return Err(SpcPlotError::TooFew {
            dimension: series.dimension.to_owned(),
            n: series.values.iter().filter(|v| v.is_finite()).count(),
        });
    }
    Ok(())
}

fn draw_control_chart(
    rgb: &mut [u8],
    size: (u32, u32),
    series: &SpcSeries,
    chart: &ControlLines,
) -> DrawResult {
    let root = area(rgb, size);
    root.fill(&BACKGROUND)?;
    let beyond = format!(
        "{} of {} pieces beyond the control limits (red); UCL/LCL = CL +- 2.66 MR-bar, \
         LSL/USL = grade-1 limits",
        chart.beyond.len(),
        series.values.len()
    );
    titles(
        &root,
        &format!("{}: individuals and moving range (I-MR)", series.dimension),
        &[series.subtitle, series.figures, &beyond],
    )?;
    let body = root.margin(78, 0, 0, 0);
    let (upper, lower) = body.split_vertically(body.dim_in_pixel().1 * 62 / 100);
    individuals_panel(&root, &upper, series, chart)?;
    moving_range_panel(&root, &lower, series, chart)?;
    root.present()
}

/// The I-MR control chart of `series` as RGB pixels of `size` (row-major).
pub fn control_chart_rgb(series: &SpcSeries, size: (u32, u32)) -> Result<Vec<u8>, SpcPlotError> {
    checked(series)?;
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    draw_control_chart(&mut rgb, size, series, &series.lines)
        .map_err(|e| draw_error(series, "control chart")(e.to_string()))?;
    Ok(rgb)
}

/// The I-MR control chart of `series` as a PNG of `size` ([`CONTROL_CHART_SIZE`] for a report).
pub fn control_chart_png(series: &SpcSeries, size: (u32, u32)) -> Result<Vec<u8>, SpcPlotError> {
    let rgb = control_chart_rgb(series, size)?;
    encode_png(size.0, size.1, &rgb).map_err(|e| draw_error(series, "control chart")(e.to_string()))
}

/// The quantile `q` (0–1) of sorted values, interpolated linearly.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let at = q * (sorted.len() - 1) as f64;
    let (below, above) = (at.floor() as usize, at.ceil() as usize);
    sorted[below] + (sorted[above] - sorted[below]) * (at - below as f64)
}

/// Bins for the histogram by the Freedman–Diaconis rule (width 2·IQR / ∛n), which a few
/// rejected pieces far out do not coarsen as they would a rule on the range or on s; 5 to 50.
fn bin_count(values: &[f64]) -> usize {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let iqr = quantile(&sorted, 0.75) - quantile(&sorted, 0.25);
    let range = sorted[sorted.len() - 1] - sorted[0];
    let width = 2.0 * iqr / (values.len() as f64).cbrt();
    let bins = if width > 0.0 {
        (range / width).ceil()
    } else {
        (values.len() as f64).sqrt().ceil()
    };
    (bins as usize).clamp(5, 50)
}

/// Pieces per bin of `values` over `bins` equal bins from their minimum to their maximum;
/// returns the first bin's start, the bin width and the counts.
fn bin(values: &[f64], bins: usize) -> (f64, f64, Vec<usize>) {
    let (first, last) = span(values.iter().copied());
    let width = if last > first {
        (last - first) / bins as f64
    } else {
        1e-3
    };
    let first = if last > first {
        first
    } else {
        first - width * bins as f64 / 2.0
    };
    let mut counts = vec![0usize; bins];
    for v in values {
        let k = (((v - first) / width).floor().max(0.0) as usize).min(bins - 1);
        counts[k] += 1;
    }
    (first, width, counts)
}

/// The normal density with the overall mean and sigma, scaled to pieces per bin.
fn normal_curve(series: &SpcSeries, width: f64, range: &std::ops::Range<f64>) -> Vec<(f64, f64)> {
    let (n, mean, sd) = (
        series.values.len() as f64,
        series.lines.center,
        series.sd_overall,
    );
    let scale = n * width / (sd * (2.0 * std::f64::consts::PI).sqrt());
    (0..=200)
        .map(|k| range.start + (range.end - range.start) * f64::from(k) / 200.0)
        .map(|x| (x, scale * (-0.5 * ((x - mean) / sd).powi(2)).exp()))
        .collect()
}

fn draw_histogram(rgb: &mut [u8], size: (u32, u32), series: &SpcSeries) -> DrawResult {
    let root = area(rgb, size);
    root.fill(&BACKGROUND)?;
    titles(
        &root,
        &format!("{}: histogram against the grade-1 limits", series.dimension),
        &[
            series.subtitle,
            series.figures,
            "bars: pieces per bin; curve: normal with the overall mean and s",
        ],
    )?;
    let body = root.margin(78, 0, 0, 0);
    let values = series.values;
    let bins = bin_count(values);
    let (first, width, counts) = bin(values, bins);
    let (lo, hi) = span(values.iter().copied().chain([series.lower, series.upper]));
    let x_range = padded(lo, hi, 0.05);
    let curve = if series.sd_overall > 0.0 && series.sd_overall.is_finite() {
        normal_curve(series, width, &x_range)
    } else {
        Vec::new()
    };
    let top = span(
        counts
            .iter()
            .map(|&c| c as f64)
            .chain(curve.iter().map(|p| p.1)),
    )
    .1;
    let mut plot = ChartBuilder::on(&body)
        .margin(10)
        .margin_right(30)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x_range.clone(), 0.0..top * 1.25 + 1.0)?;
    plot.configure_mesh()
        .bold_line_style(GRID)
        .light_line_style(BACKGROUND)
        .x_desc(format!("{} / mm", series.dimension))
        .y_desc("pieces")
        .x_labels(8)
        .y_labels(8)
        .x_label_formatter(&|v| format!("{v:.2}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(("sans-serif", TEXT))
        .axis_desc_style(("sans-serif", TEXT))
        .draw()?;
    plot.draw_series(counts.iter().enumerate().map(|(k, &c)| {
        let x0 = first + k as f64 * width;
        Rectangle::new([(x0, 0.0), (x0 + width, c as f64)], BARS.filled())
    }))?;
    plot.draw_series(LineSeries::new(curve, VALUE.stroke_width(2)))?;
    let y_top = plot.y_range().end;
    let lines = [
        (
            series.lower,
            TOLERANCE,
            format!("LSL {:.3}", series.lower),
            HPos::Left,
            0,
        ),
        (
            series.upper,
            TOLERANCE,
            format!("USL {:.3}", series.upper),
            HPos::Right,
            0,
        ),
        (
            series.lines.center,
            CENTER,
            format!("mean {:.3}", series.lines.center),
            HPos::Center,
            1,
        ),
    ];
    for (x, color, label, h_pos, row) in lines {
        plot.draw_series(LineSeries::new(
            [(x, 0.0), (x, y_top)],
            color.stroke_width(2),
        ))?;
        let (px, py) = plot.backend_coord(&(x, y_top));
        let dx = match h_pos {
            HPos::Left => 6,
            HPos::Right => -6,
            HPos::Center => 0,
        };
        let style = ("sans-serif", TEXT)
            .into_font()
            .color(&color)
            .pos(Pos::new(h_pos, VPos::Top));
        root.draw(&Text::new(label, (px + dx, py + 6 + 22 * row), style))?;
    }
    root.present()
}

/// The histogram of `series` as a PNG of `size` ([`HISTOGRAM_SIZE`] for a report).
pub fn histogram_png(series: &SpcSeries, size: (u32, u32)) -> Result<Vec<u8>, SpcPlotError> {
    checked(series)?;
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    let failed = draw_error(series, "histogram");
    draw_histogram(&mut rgb, size, series).map_err(|e| failed(e.to_string()))?;
    encode_png(size.0, size.1, &rgb).map_err(|e| failed(e.to_string()))
}

/// Writes `DIR/<dimension>_imr.png` and `DIR/<dimension>_hist.png` for each series (creating
/// `dir` if needed) and returns the files written. A series with fewer than 2 values is an
/// error naming its dimension, before anything is written.
pub fn write_spc_plots(dir: &Path, series: &[SpcSeries]) -> Result<Vec<PathBuf>, SpcPlotError> {
    for s in series {
        checked(s)?;
    }
    std::fs::create_dir_all(dir).map_err(|source| SpcPlotError::Write {
        path: dir.to_owned(),
        source,
    })?;
    let mut written = Vec::new();
    for s in series {
        let pictures = [
            ("imr", control_chart_png(s, CONTROL_CHART_SIZE)?),
            ("hist", histogram_png(s, HISTOGRAM_SIZE)?),
        ];
        for (kind, png) in pictures {
            let path = dir.join(format!("{}_{kind}.png", s.dimension));
            std::fs::write(&path, png).map_err(|source| SpcPlotError::Write {
                path: path.clone(),
                source,
            })?;
            written.push(path);
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capability::spc::{capability, individuals_chart};

    /// Draws `values` against 98..102 with the figures `capability::spc` makes of them, as a
    /// caller does.
    fn drawn<R>(values: &[f64], draw: impl FnOnce(&SpcSeries) -> R) -> R {
        let chart = individuals_chart(values);
        let c = capability(values, 98.0, 102.0);
        let figures = c.map(|c| c.summary()).unwrap_or_default();
        let empty: &[usize] = &[];
        let lines = ControlLines {
            center: chart.as_ref().map_or(0.0, |c| c.center),
            ucl: chart.as_ref().map_or(0.0, |c| c.ucl),
            lcl: chart.as_ref().map_or(0.0, |c| c.lcl),
            mr_center: chart.as_ref().map_or(0.0, |c| c.mr_center),
            mr_ucl: chart.as_ref().map_or(0.0, |c| c.mr_ucl),
            beyond: chart.as_ref().map_or(empty, |c| &c.beyond),
            mr_beyond: chart.as_ref().map_or(empty, |c| &c.mr_beyond),
        };
        draw(&SpcSeries {
            dimension: "length",
            values,
            lower: 98.0,
            upper: 102.0,
            subtitle: "test",
            lines,
            sd_overall: c.map_or(0.0, |c| c.sd_overall),
            figures: &figures,
        })
    }

    fn decoded(png: &[u8]) -> image::RgbImage {
        image::load_from_memory(png).expect("a PNG").to_rgb8()
    }

    #[test]
    fn the_pictures_are_pngs_of_the_asked_size_with_red_for_points_beyond() {
        let mut values: Vec<f64> = (0..40).map(|i| 100.0 + 0.1 * f64::from(i % 5)).collect();
        let red = |img: &image::RgbImage| img.pixels().filter(|p| p.0 == [230, 0, 0]).count();
        let calm = drawn(&values, |s| control_chart_png(s, (900, 600))).expect("drawn");
        let calm = decoded(&calm);
        assert_eq!(calm.dimensions(), (900, 600));
        assert_eq!(red(&calm), 0, "nothing beyond: no red point");
        values[20] = 101.5;
        let spike = drawn(&values, |s| control_chart_png(s, (900, 600))).expect("drawn");
        assert!(red(&decoded(&spike)) > 20, "the spike is marked");
        let hist = drawn(&values, |s| histogram_png(s, HISTOGRAM_SIZE)).expect("drawn");
        assert_eq!(decoded(&hist).dimensions(), HISTOGRAM_SIZE);
    }

    #[test]
    fn too_few_values_are_refused_naming_the_dimension() {
        let err = drawn(&[100.0], |s| control_chart_png(s, CONTROL_CHART_SIZE)).expect_err("1");
        assert!(
            err.to_string().starts_with("length: 1 valid values"),
            "{err}"
        );
        let dir = tempfile::tempdir().expect("temp dir");
        assert!(drawn(&[], |s| write_spc_plots(dir.path(), &[*s])).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 0);
    }

    #[test]
    fn constant_values_still_draw() {
        let values = [100.0; 6];
        assert!(drawn(&values, |s| control_chart_png(s, CONTROL_CHART_SIZE)).is_ok());
        assert!(drawn(&values, |s| histogram_png(s, HISTOGRAM_SIZE)).is_ok());
    }
}
