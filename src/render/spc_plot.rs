//! The SPC pictures of one dimension, as a person puts them in a report: the individuals /
//! moving-range (I-MR) control chart and the histogram against the specification limits
//! (those pass/fail uses: the recipe's required grade or its absolute limits, named on the
//! chart). Axes carry ticks and units (mm) with as many decimals as their step needs, the x
//! axis the pieces' numbers; the control lines (UCL, CL, LCL) and the tolerance lines (LSL,
//! USL) are drawn and labelled with their values; points beyond the control limits are red,
//! points out of specification are boxed in purple. The figures are
//! [`crate::capability::spc`]'s, passed in by the caller (render draws them: it sits above
//! capability in the module graph, and capability names nothing of render's); text is DejaVu
//! Sans ([`crate::render`]'s embedded font). Each picture is available as PNG bytes (for the
//! status page), as SVG, and as files (`treadgauge stats --plot DIR`).

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::capability::run_rules::{RunRule, RunRuleFindings};
use crate::capability::spc::IndividualsChart;
use crate::render::font_backend::{Drawn, FAMILY, area, encode_png, svg_area, tick_decimals};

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
    /// The points the Western Electric run rules flag (rule 1 is `beyond`; rules 2–4 get
    /// their own marker).
    pub run_rules: &'a RunRuleFindings,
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
            run_rules: &chart.run_rules,
        }
    }
}

/// One dimension's values, limits and figures, as drawn.
#[derive(Debug, Clone)]
pub struct SpcSeries<'a> {
    /// The dimension's name (`length`, …): the pictures' titles and file names.
    pub dimension: &'a str,
    /// The valid values in production order, mm.
    pub values: &'a [f64],
    /// Each value's piece number (the x axis' labels); empty: the values are numbered from 1.
    pub piece_no: &'a [u32],
    /// The x axis by the values' times instead of by piece (then `piece_no` is not shown).
    pub time_axis: Option<TimeAxis<'a>>,
    /// The lower specification limit (LSL), mm; `-inf` for none.
    pub lower: f64,
    /// The upper specification limit (USL), mm; `+inf` for none.
    pub upper: f64,
    /// What the limits are (`grade 2`, `recipe limits`): the charts name it.
    pub limits: String,
    /// Indices of the values outside LSL..USL.
    pub out_of_spec: &'a [usize],
    /// A second title line: what was selected (recipe, pieces, time span).
    pub subtitle: &'a str,
    /// The control chart's lines, from the same values.
    pub lines: ControlLines<'a>,
    /// The overall (sample) standard deviation of the values, mm: the histogram's normal curve.
    pub sd_overall: f64,
    /// The capability figures in one line (`capability::spc::Capability::summary`).
    pub figures: &'a str,
}

/// An x axis of clock time: each value at its time, ticks at round clock times, the date in
/// the axis title, and the line between the points broken where production paused.
#[derive(Debug, Clone, Copy)]
pub struct TimeAxis<'a> {
    /// Each value's time, µs since the Unix epoch, ascending (as the values).
    pub time_us: &'a [u64],
    /// The labels' clock: its offset from UTC, s (0 for UTC; the caller takes a local zone's
    /// offset at the first value).
    pub offset_s: i32,
    /// The clock's name in the axis title (`UTC`, `local time UTC+01:00`).
    pub zone: &'a str,
}

/// A pause longer than this many times the median spacing of the pieces breaks the chart's
/// line: the points on either side are not joined, so a reader sees the pause as a pause.
pub const GAP_FACTOR: f64 = 5.0;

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
    /// Writing a picture (or making its directory) failed.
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
/// The box around a point out of specification.
pub const OUT_OF_SPEC: RGBColor = RGBColor(150, 0, 200);
/// The marker of a point a Western Electric rule 2–4 flags.
pub const RUN_RULE: RGBColor = RGBColor(240, 140, 0);
const BARS: RGBColor = RGBColor(170, 170, 170);
const GRID: RGBColor = RGBColor(232, 232, 232);

/// Text sizes (plotters' sizes: a line height, the em is 1 / 1.24 of it): the title, the
/// labels and ticks, the subtitles.
const TITLE: u32 = 24;
const TEXT: u32 = 18;
const SMALL: u32 = 16;
/// Room right of the plots for the line labels.
const LABEL_MARGIN: u32 = 170;
/// The title block's height, px.
const HEADER: u32 = 92;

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
    let mut marks = vec![
        mark(series.upper, TOLERANCE, false, "USL"),
        mark(chart.ucl, CONTROL, true, "UCL"),
        mark(chart.center, CENTER, false, "CL"),
        mark(chart.lcl, CONTROL, true, "LCL"),
        mark(series.lower, TOLERANCE, false, "LSL"),
    ];
    // An open side of a one-sided specification has no line.
    marks.retain(|m| m.at.is_finite());
    marks
}

/// `lo..hi` widened by a share of its width on both sides (a flat range gets a small width).
fn padded(lo: f64, hi: f64, share: f64) -> std::ops::Range<f64> {
    let pad = ((hi - lo) * share).max(1e-3);
    lo - pad..hi + pad
}

fn span(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    values
        .into_iter()
        .filter(|v| v.is_finite())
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

fn font(size: u32, color: RGBColor) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&color)
}

/// Labels to the right of a chart at the pixel rows `ys` (each with its colour and text),
/// pushed apart so that none overlaps its neighbour.
fn right_labels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    x: i32,
    mut labels: Vec<(i32, RGBColor, String)>,
) -> Drawn<DB> {
    labels.sort_by_key(|l| l.0);
    let height = 20;
    let mut next_free = i32::MIN;
    for (y, color, text) in labels {
        let y = (y - height / 2).max(next_free);
        next_free = y + height;
        root.draw(&Text::new(text, (x, y), font(TEXT, color)))?;
    }
    Ok(())
}

/// Labels in one row at `y`, each centred on its x where there is room, pushed right of its
/// left neighbour where there is not, and the row pulled back inside `width`.
fn top_labels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    y: i32,
    width: i32,
    mut labels: Vec<(i32, RGBColor, String)>,
) -> Drawn<DB> {
    labels.sort_by_key(|l| l.0);
    let style = font(TEXT, BLACK);
    let mut placed: Vec<(i32, i32, RGBColor, String)> = Vec::new();
    let mut next_free = i32::MIN;
    for (x, color, text) in labels {
        let w = root.estimate_text_size(&text, &style)?.0 as i32;
        let left = (x - w / 2).max(next_free).max(4);
        next_free = left + w + 14;
        placed.push((left, w, color, text));
    }
    let overflow = placed
        .last()
        .map_or(0, |(l, w, ..)| (l + w + 4 - width).max(0));
    for (left, _, color, text) in placed {
        root.draw(&Text::new(
            text,
            ((left - overflow).max(4), y),
            font(TEXT, color),
        ))?;
    }
    Ok(())
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn horizontal_lines<DB: DrawingBackend>(chart: &mut Chart<DB>, marks: &[Mark]) -> Drawn<DB> {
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

/// The values as a line with a dot at each, the ones in `beyond` red and larger, the ones in
/// `out_of_spec` boxed. The line is broken before each index in `starts` (after a pause).
fn points<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    values: &[(f64, f64)],
    starts: &[usize],
    beyond: &[usize],
    out_of_spec: &[usize],
) -> Drawn<DB> {
    let radius = if values.len() > 200 { 2 } else { 3 };
    let mut bounds: Vec<usize> = starts
        .iter()
        .copied()
        .filter(|&s| s < values.len())
        .collect();
    bounds.insert(0, 0);
    bounds.push(values.len());
    bounds.dedup();
    for stretch in bounds.windows(2) {
        let line = values[stretch[0]..stretch[1]].iter().copied();
        chart.draw_series(LineSeries::new(line, VALUE.mix(0.45)))?;
    }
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
    let side = radius + 9;
    chart.draw_series(out_of_spec.iter().filter_map(|&i| values.get(i)).map(|&p| {
        EmptyElement::at(p)
            + Rectangle::new([(-side, -side), (side, side)], OUT_OF_SPEC.stroke_width(3))
    }))?;
    Ok(())
}

/// Beyond this many flagged points the rule numbers beside the markers are left out (they
/// would overlap); the legend still counts them.
const RULE_NUMBERS_UP_TO: usize = 40;

/// The points Western Electric rules 2–4 flag: an orange triangle above each, with the rules'
/// numbers beside it (rule 1 is "beyond the control limits": those points are already red).
fn run_rule_marks<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    values: &[(f64, f64)],
    rules: &RunRuleFindings,
) -> Drawn<DB> {
    let flagged: Vec<(usize, String)> = rules
        .any()
        .into_iter()
        .filter_map(|i| {
            let numbers: Vec<String> = (rules.rules_at(i).into_iter())
                .filter(|&r| r != RunRule::OneBeyond3.number())
                .map(|r| r.to_string())
                .collect();
            (!numbers.is_empty()).then(|| (i, numbers.join(",")))
        })
        .collect();
    let numbered = flagged.len() <= RULE_NUMBERS_UP_TO;
    chart.draw_series(flagged.iter().filter_map(|(i, numbers)| {
        let &p = values.get(*i)?;
        let label = if numbered {
            numbers.clone()
        } else {
            String::new()
        };
        Some(
            EmptyElement::at(p)
                + Polygon::new(vec![(-7, -27), (7, -27), (0, -14)], RUN_RULE.filled())
                + Text::new(label, (9, -34), font(SMALL, RUN_RULE)),
        )
    }))?;
    Ok(())
}

/// The x position of each value: its number from 1, or on a time axis its time in seconds
/// after the first value's.
fn x_positions(series: &SpcSeries) -> Vec<f64> {
    match series.time_axis {
        Some(axis) => {
            let t0 = axis.time_us.first().copied().unwrap_or(0);
            (axis.time_us.iter())
                .map(|&t| t.saturating_sub(t0) as f64 / 1e6)
                .collect()
        }
        None => (1..=series.values.len()).map(|i| i as f64).collect(),
    }
}

/// The x axis' range for the positions `xs`.
fn x_range(series: &SpcSeries, xs: &[f64]) -> std::ops::Range<f64> {
    match series.time_axis {
        Some(_) => {
            let last = xs.last().copied().unwrap_or(0.0);
            let pad = (last * 0.03).max(0.5);
            -pad..last + pad
        }
        None => 0.0..series.values.len() as f64 + 1.0,
    }
}

/// Where the line starts again after a pause: the indices `i` whose step `xs[i] − xs[i−1]` is
/// more than [`GAP_FACTOR`] times the median step (of the steps longer than 0).
fn pauses(xs: &[f64]) -> Vec<usize> {
    let mut steps: Vec<f64> = xs
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|s| *s > 0.0)
        .collect();
    if steps.is_empty() {
        return Vec::new();
    }
    steps.sort_by(f64::total_cmp);
    let limit = GAP_FACTOR * steps[steps.len() / 2];
    (1..xs.len())
        .filter(|&i| xs[i] - xs[i - 1] > limit)
        .collect()
}

/// The steps a clock axis may take, s: round times a reader expects on a shift's chart.
const CLOCK_STEPS_S: [i64; 18] = [
    1, 2, 5, 10, 15, 30, 60, 120, 300, 600, 900, 1800, 3600, 7200, 10_800, 21_600, 43_200, 86_400,
];

/// A tick of a clock axis: where (s since the epoch on the labels' clock) and its label.
#[derive(Debug, Clone, PartialEq)]
struct ClockTick {
    at: i64,
    label: String,
}

/// The calendar date of `s` seconds since the epoch on the labels' clock, `2026-12-15`.
fn clock_date(s: i64, format: &str) -> String {
    jiff::Timestamp::from_second(s)
        .map_or_else(|_| String::new(), |t| t.strftime(format).to_string())
}

/// At most `max` ticks at round clock times in `start..=end` (s since the epoch on the labels'
/// clock): `14:05` (`14:05:30` for steps under a minute); a tick on a later day than the one
/// before it carries its date (`12-16 00:00`), a step of a day or more only the date.
fn clock_ticks(start: f64, end: f64, max: usize) -> Vec<ClockTick> {
    let span = (end - start).max(0.0);
    let max = max.max(1) as f64;
    let step = CLOCK_STEPS_S
        .into_iter()
        .find(|&s| span / s as f64 <= max)
        .unwrap_or_else(|| 86_400 * (span / max / 86_400.0).ceil().max(1.0) as i64);
    let mut ticks = Vec::new();
    let mut day = None;
    let mut at = (start / step as f64).ceil() as i64 * step;
    while at as f64 <= end {
        let clock = at.rem_euclid(86_400);
        let time = if step >= 86_400 {
            clock_date(at, "%m-%d")
        } else if step < 60 {
            format!(
                "{:02}:{:02}:{:02}",
                clock / 3600,
                clock % 3600 / 60,
                clock % 60
            )
        } else {
            format!("{:02}:{:02}", clock / 3600, clock % 3600 / 60)
        };
        let today = at.div_euclid(86_400);
        let label = match day {
            Some(before) if before != today && step < 86_400 => {
                format!("{} {time}", clock_date(at, "%m-%d"))
            }
            _ => time,
        };
        day = Some(today);
        ticks.push(ClockTick { at, label });
        at += step;
    }
    ticks
}

/// The time axis' title: the clock and the date(s), `time (UTC), 2026-12-15`.
fn time_title(axis: &TimeAxis) -> String {
    let local = |us: Option<&u64>| us.map(|&t| (t / 1_000_000) as i64 + i64::from(axis.offset_s));
    let first = local(axis.time_us.first()).map(|s| clock_date(s, "%Y-%m-%d"));
    let last = local(axis.time_us.last()).map(|s| clock_date(s, "%Y-%m-%d"));
    match (first, last) {
        (Some(a), Some(b)) if a != b => format!("time ({}), {a} to {b}", axis.zone),
        (Some(a), _) => format!("time ({}), {a}", axis.zone),
        _ => format!("time ({})", axis.zone),
    }
}

/// The time axis' grid lines and labels (plotters' own ticks are round numbers of seconds,
/// not round clock times).
fn time_ticks<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &mut Chart<DB>,
    axis: &TimeAxis,
) -> Drawn<DB> {
    let t0 = axis.time_us.first().copied().unwrap_or(0);
    let origin = (t0 / 1_000_000) as f64 + (t0 % 1_000_000) as f64 / 1e6 + f64::from(axis.offset_s);
    let (x, y) = (chart.x_range(), chart.y_range());
    let ticks = clock_ticks(origin + x.start, origin + x.end, 10);
    let at = |t: &ClockTick| t.at as f64 - origin;
    chart.draw_series(
        (ticks.iter()).map(|t| PathElement::new(vec![(at(t), y.start), (at(t), y.end)], GRID)),
    )?;
    let style = font(TEXT, BLACK).pos(Pos::new(HPos::Center, VPos::Top));
    for tick in &ticks {
        let (px, py) = chart.backend_coord(&(at(tick), y.start));
        root.draw(&Text::new(tick.label.clone(), (px, py + 6), style.clone()))?;
    }
    Ok(())
}

/// The x axis' label of position `x` (1-based): the piece number there, blank between pieces.
fn piece_label(piece_no: &[u32], x: f64) -> String {
    let at = x.round();
    if (x - at).abs() > 1e-6 || at < 1.0 {
        return String::new();
    }
    let index = at as usize - 1;
    match piece_no.get(index) {
        Some(no) => no.to_string(),
        None if piece_no.is_empty() => format!("{at:.0}"),
        None => String::new(),
    }
}

fn mesh<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &mut Chart<DB>,
    series: &SpcSeries,
    y_desc: &str,
) -> Drawn<DB> {
    let y = chart.y_range();
    let decimals = tick_decimals(y, 8);
    let x_desc = match (&series.time_axis, series.piece_no.is_empty()) {
        (Some(axis), _) => time_title(axis),
        (None, true) => "piece (in production order)".to_owned(),
        (None, false) => "piece no. (in production order)".to_owned(),
    };
    let piece_no = series.piece_no;
    let x_label = |v: &f64| piece_label(piece_no, *v);
    let y_label = |v: &f64| format!("{v:.decimals$}");
    let mut mesh = chart.configure_mesh();
    mesh.bold_line_style(GRID)
        .light_line_style(BACKGROUND)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .y_labels(8)
        .y_label_formatter(&y_label)
        .label_style((FAMILY, TEXT))
        .axis_desc_style((FAMILY, TEXT));
    if series.time_axis.is_some() {
        // Ticks at round clock times are drawn by `time_ticks`.
        mesh.x_labels(0);
    } else {
        mesh.x_labels(12).x_label_formatter(&x_label);
    }
    mesh.draw()?;
    match &series.time_axis {
        Some(axis) => time_ticks(root, chart, axis),
        None => Ok(()),
    }
}

fn individuals_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panel: &DrawingArea<DB, Shift>,
    series: &SpcSeries,
    chart: &ControlLines,
) -> Drawn<DB> {
    let marks = marks_for(chart, series);
    let (lo, hi) = span(
        series
            .values
            .iter()
            .copied()
            .chain(marks.iter().map(|m| m.at)),
    );
    let xs = x_positions(series);
    let x_range = x_range(series, &xs);
    let x_end = x_range.end;
    let mut plot = ChartBuilder::on(panel)
        .margin(10)
        .margin_top(34)
        .margin_right(LABEL_MARGIN)
        .x_label_area_size(50)
        .y_label_area_size(110)
        .build_cartesian_2d(x_range, padded(lo, hi, 0.06))?;
    mesh(
        root,
        &mut plot,
        series,
        &format!("{} / mm", series.dimension),
    )?;
    horizontal_lines(&mut plot, &marks)?;
    let values: Vec<(f64, f64)> = xs
        .iter()
        .copied()
        .zip(series.values.iter().copied())
        .collect();
    let starts = pauses(&xs);
    points(
        &mut plot,
        &values,
        &starts,
        chart.beyond,
        series.out_of_spec,
    )?;
    run_rule_marks(&mut plot, &values, chart.run_rules)?;
    let label_x = plot.backend_coord(&(x_end, lo)).0 + 8;
    let labels = marks
        .iter()
        .map(|m| (plot.backend_coord(&(0.0, m.at)).1, m.color, m.label.clone()))
        .collect();
    right_labels(root, label_x, labels)
}

fn moving_range_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panel: &DrawingArea<DB, Shift>,
    series: &SpcSeries,
    chart: &ControlLines,
) -> Drawn<DB> {
    let xs = x_positions(series);
    // The moving range ending at value i is drawn at value i's position.
    let ranges: Vec<(f64, f64)> = series
        .values
        .windows(2)
        .zip(xs.iter().skip(1))
        .map(|(w, &x)| (x, (w[1] - w[0]).abs()))
        .collect();
    let top = span(ranges.iter().map(|r| r.1)).1.max(chart.mr_ucl);
    let x_range = x_range(series, &xs);
    let x_end = x_range.end;
    let mut plot = ChartBuilder::on(panel)
        .margin(10)
        .margin_right(LABEL_MARGIN)
        .x_label_area_size(50)
        .y_label_area_size(110)
        .build_cartesian_2d(x_range, 0.0..(top * 1.12).max(1e-3))?;
    // A short name: the panel is low and the rotated name must fit beside it.
    mesh(root, &mut plot, series, "MR / mm")?;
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
    // `mr_beyond` holds the later value's index i (≥ 1); the ranges vector starts at i = 1.
    let beyond: Vec<usize> = chart.mr_beyond.iter().map(|i| i - 1).collect();
    let starts: Vec<usize> = pauses(&xs)
        .into_iter()
        .filter_map(|i| i.checked_sub(1))
        .collect();
    points(&mut plot, &ranges, &starts, &beyond, &[])?;
    let label_x = plot.backend_coord(&(x_end, 0.0)).0 + 8;
    let labels = marks
        .iter()
        .map(|m| (plot.backend_coord(&(0.0, m.at)).1, m.color, m.label.clone()))
        .collect();
    right_labels(root, label_x, labels)
}

fn titles<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    lines: &[&str],
) -> Drawn<DB> {
    root.draw(&Text::new(title.to_owned(), (14, 8), font(TITLE, BLACK)))?;
    for (k, line) in lines.iter().enumerate() {
        root.draw(&Text::new(
            (*line).to_owned(),
            (14, 36 + 18 * k as i32),
            font(SMALL, VALUE),
        ))?;
    }
    Ok(())
}

/// Refuses a series that cannot be drawn: fewer than 2 values, or one not finite, or a time
/// axis whose times do not match the values one for one.
fn checked(series: &SpcSeries) -> Result<(), SpcPlotError> {
    let finite = series.values.iter().all(|v| v.is_finite());
    if series.values.len() < 2 || !finite {
        return Err(SpcPlotError::TooFew {
            dimension: series.dimension.to_owned(),
            n: series.values.iter().filter(|v| v.is_finite()).count(),
        });
    }
    if let Some(axis) = &series.time_axis {
        let ordered = axis.time_us.windows(2).all(|w| w[0] <= w[1]);
        if axis.time_us.len() != series.values.len() || !ordered {
            return Err(SpcPlotError::Draw {
                dimension: series.dimension.to_owned(),
                what: "control chart",
                message: format!(
                    "{} times for {} values (or not in order): no time axis",
                    axis.time_us.len(),
                    series.values.len()
                ),
            });
        }
    }
    Ok(())
}

/// The control chart's title block is this much taller than the histogram's: one more line.
const RULES_LINE: u32 = 18;

fn draw_control_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    series: &SpcSeries,
    chart: &ControlLines,
) -> Drawn<DB> {
    root.fill(&BACKGROUND)?;
    let legend = format!(
        "red: {} of {} beyond the control limits (UCL/LCL = CL +- 2.66 MR-bar); purple box: \
         {} outside LSL/USL ({})",
        chart.beyond.len(),
        series.values.len(),
        series.out_of_spec.len(),
        series.limits
    );
    let count = |rule: RunRule| chart.run_rules.of(rule).len();
    let rules = format!(
        "orange triangle: Western Electric rule 2 (2 of 3 beyond 2σ) {}, rule 3 (4 of 5 beyond \
         1σ) {}, rule 4 (8 in a row on one side) {} points; rule 1 = red; σ = MR-bar / 1.128",
        count(RunRule::TwoOfThreeBeyond2),
        count(RunRule::FourOfFiveBeyond1),
        count(RunRule::EightOnOneSide),
    );
    titles(
        root,
        &format!(
            "{}: individuals and moving range (I-MR), limits {}",
            series.dimension, series.limits
        ),
        &[series.subtitle, series.figures, &legend, &rules],
    )?;
    let body = root.margin(HEADER + RULES_LINE, 0, 0, 0);
    let (upper, lower) = body.split_vertically(body.dim_in_pixel().1 * 62 / 100);
    individuals_panel(root, &upper, series, chart)?;
    moving_range_panel(root, &lower, series, chart)?;
    root.present()
}

/// The I-MR control chart of `series` as RGB pixels of `size` (row-major).
pub fn control_chart_rgb(series: &SpcSeries, size: (u32, u32)) -> Result<Vec<u8>, SpcPlotError> {
    checked(series)?;
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    draw_control_chart(&area(&mut rgb, size), series, &series.lines)
        .map_err(|e| draw_error(series, "control chart")(e.to_string()))?;
    Ok(rgb)
}

/// The I-MR control chart of `series` as a PNG of `size` ([`CONTROL_CHART_SIZE`] for a report).
pub fn control_chart_png(series: &SpcSeries, size: (u32, u32)) -> Result<Vec<u8>, SpcPlotError> {
    let rgb = control_chart_rgb(series, size)?;
    encode_png(size.0, size.1, &rgb).map_err(|e| draw_error(series, "control chart")(e.to_string()))
}

/// The I-MR control chart of `series` as an SVG document of `size` (its text as `<text>`).
pub fn control_chart_svg(series: &SpcSeries, size: (u32, u32)) -> Result<String, SpcPlotError> {
    checked(series)?;
    let mut svg = String::new();
    {
        let root = svg_area(&mut svg, size);
        draw_control_chart(&root, series, &series.lines)
            .map_err(|e| draw_error(series, "control chart")(e.to_string()))?;
    }
    Ok(svg)
}

/// The quantile `q` (0–1) of sorted values, interpolated linearly.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let at = q * (sorted.len() - 1) as f64;
    let (below, above) = (at.floor() as usize, at.ceil() as usize);
    sorted[below] + (sorted[above] - sorted[below]) * (at - below as f64)
}

/// The nice number (1, 2, 2.5 or 5 times a power of ten) nearest above `raw`.
fn nice_width(raw: f64) -> f64 {
    let power = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .find(|&m| m * power >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0);
    step * power
}

/// The histogram's bin width, mm: the Freedman–Diaconis width 2·IQR / ∛n (which a few rejected
/// pieces far out do not coarsen as they would a rule on the range or on s), rounded up to a
/// nice number so that it can be stated, and widened so that the data span at most 40 bins.
fn bin_width(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let iqr = quantile(&sorted, 0.75) - quantile(&sorted, 0.25);
    let range = sorted[sorted.len() - 1] - sorted[0];
    let mut raw = 2.0 * iqr / (values.len() as f64).cbrt();
    if raw <= 0.0 || !raw.is_finite() {
        raw = range / (values.len() as f64).sqrt().ceil().max(1.0);
    }
    if raw <= 0.0 || !raw.is_finite() {
        return 1e-3;
    }
    nice_width(raw.max(range / 40.0))
}

/// Pieces per bin of `values` in bins of `width` aligned to multiples of it; returns the first
/// bin's start and the counts.
fn bin(values: &[f64], width: f64) -> (f64, Vec<usize>) {
    let (lo, hi) = span(values.iter().copied());
    // A hair of slack: 100 / 0.2 is 499.999… in binary, and the bin must start at 100.
    let first = (lo / width + 1e-9).floor() * width;
    let bins = (((hi - first) / width).floor() as usize + 1).max(1);
    let mut counts = vec![0usize; bins];
    for v in values {
        let k = (((v - first) / width).floor().max(0.0) as usize).min(bins - 1);
        counts[k] += 1;
    }
    (first, counts)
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

/// The histogram's x range: the bins and the normal curve's ±3 s, widened to a limit only
/// when that stays within twice the data's width (a limit farther out would squeeze the bars
/// to hairlines; it is then named at the axis' edge instead).
fn histogram_range(series: &SpcSeries, first: f64, last: f64) -> std::ops::Range<f64> {
    let sd = if series.sd_overall.is_finite() {
        series.sd_overall
    } else {
        0.0
    };
    let (lo, hi) = (
        first.min(series.lines.center - 3.0 * sd),
        last.max(series.lines.center + 3.0 * sd),
    );
    let reach = 2.0 * (hi - lo).max(1e-3);
    let lo = if series.lower.is_finite() && series.lower >= lo - reach {
        lo.min(series.lower)
    } else {
        lo
    };
    let hi = if series.upper.is_finite() && series.upper <= hi + reach {
        hi.max(series.upper)
    } else {
        hi
    };
    padded(lo, hi, 0.04)
}

fn draw_histogram<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    series: &SpcSeries,
) -> Drawn<DB> {
    root.fill(&BACKGROUND)?;
    let values = series.values;
    let width = bin_width(values);
    let (first, counts) = bin(values, width);
    let last = first + width * counts.len() as f64;
    let x_range = histogram_range(series, first, last);
    // The width exactly as it is (a nice number: 0.05, 0.2, 2.5).
    let width_decimals = (0..=6)
        .find(|&d| {
            let scaled = width * 10f64.powi(d);
            (scaled - scaled.round()).abs() < 1e-6
        })
        .unwrap_or(6) as usize;
    titles(
        root,
        &format!("{}: histogram, limits {}", series.dimension, series.limits),
        &[
            series.subtitle,
            series.figures,
            &format!(
                "bars: pieces per bin of {width:.width_decimals$} mm; curve: normal with the \
                 overall mean and s"
            ),
        ],
    )?;
    let body = root.margin(HEADER + 30, 0, 0, 0);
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
    let x_decimals = tick_decimals(x_range.clone(), 8);
    let mut plot = ChartBuilder::on(&body)
        .margin(10)
        .margin_right(30)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(x_range.clone(), 0.0..top * 1.1 + 1.0)?;
    plot.configure_mesh()
        .bold_line_style(GRID)
        .light_line_style(BACKGROUND)
        .x_desc(format!("{} / mm", series.dimension))
        .y_desc("pieces")
        .x_labels(8)
        .y_labels(8)
        .x_label_formatter(&|v| format!("{v:.x_decimals$}"))
        .y_label_formatter(&|v| {
            if (v - v.round()).abs() < 1e-9 {
                format!("{v:.0}")
            } else {
                String::new()
            }
        })
        .label_style((FAMILY, TEXT))
        .axis_desc_style((FAMILY, TEXT))
        .draw()?;
    plot.draw_series(counts.iter().enumerate().map(|(k, &c)| {
        let x0 = first + k as f64 * width;
        Rectangle::new([(x0, 0.0), (x0 + width, c as f64)], BARS.filled())
    }))?;
    plot.draw_series(
        counts
            .iter()
            .enumerate()
            .filter(|(_, c)| **c > 0)
            .map(|(k, &c)| {
                let x0 = first + k as f64 * width;
                Rectangle::new([(x0, 0.0), (x0 + width, c as f64)], WHITE.stroke_width(1))
            }),
    )?;
    plot.draw_series(LineSeries::new(curve, VALUE.stroke_width(2)))?;
    let y_top = plot.y_range().end;
    let lines = [
        (series.lower, TOLERANCE, "LSL"),
        (series.upper, TOLERANCE, "USL"),
        (series.lines.center, CENTER, "mean"),
    ];
    // The lines stay inside the plot; their names go in one row above it, pushed apart.
    let mut labels = Vec::new();
    let (left, right) = (
        plot.backend_coord(&(x_range.start, 0.0)).0,
        plot.backend_coord(&(x_range.end, 0.0)).0,
    );
    for (x, color, name) in lines {
        if !x.is_finite() {
            continue;
        }
        let label = format!("{name} {x:.3}");
        if x < x_range.start {
            labels.push((left, color, format!("<- {label}")));
            continue;
        }
        if x > x_range.end {
            labels.push((right, color, format!("{label} ->")));
            continue;
        }
        plot.draw_series(LineSeries::new(
            [(x, 0.0), (x, y_top)],
            color.stroke_width(2),
        ))?;
        labels.push((plot.backend_coord(&(x, y_top)).0, color, label));
    }
    let row = plot.backend_coord(&(x_range.start, y_top)).1 - 26;
    top_labels(root, row, root.dim_in_pixel().0 as i32, labels)?;
    root.present()
}

/// The histogram of `series` as a PNG of `size` ([`HISTOGRAM_SIZE`] for a report).
pub fn histogram_png(series: &SpcSeries, size: (u32, u32)) -> Result<Vec<u8>, SpcPlotError> {
    checked(series)?;
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    let failed = draw_error(series, "histogram");
    draw_histogram(&area(&mut rgb, size), series).map_err(|e| failed(e.to_string()))?;
    encode_png(size.0, size.1, &rgb).map_err(|e| failed(e.to_string()))
}

/// The histogram of `series` as an SVG document of `size`.
pub fn histogram_svg(series: &SpcSeries, size: (u32, u32)) -> Result<String, SpcPlotError> {
    checked(series)?;
    let mut svg = String::new();
    {
        let root = svg_area(&mut svg, size);
        draw_histogram(&root, series)
            .map_err(|e| draw_error(series, "histogram")(e.to_string()))?;
    }
    Ok(svg)
}

/// Writes `DIR/<dimension>_imr.png`, `DIR/<dimension>_hist.png` and the same as `.svg` for each
/// series (creating `dir` if needed) and returns the files written. A series with fewer than 2
/// values is an error naming its dimension, before anything is written.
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
            ("imr.png", control_chart_png(s, CONTROL_CHART_SIZE)?),
            ("hist.png", histogram_png(s, HISTOGRAM_SIZE)?),
            (
                "imr.svg",
                control_chart_svg(s, CONTROL_CHART_SIZE)?.into_bytes(),
            ),
            ("hist.svg", histogram_svg(s, HISTOGRAM_SIZE)?.into_bytes()),
        ];
        for (kind, bytes) in pictures {
            let path = dir.join(format!("{}_{kind}", s.dimension));
            std::fs::write(&path, bytes).map_err(|source| SpcPlotError::Write {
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
        let no_rules = RunRuleFindings::default();
        let lines = ControlLines {
            center: chart.as_ref().map_or(0.0, |c| c.center),
            ucl: chart.as_ref().map_or(0.0, |c| c.ucl),
            lcl: chart.as_ref().map_or(0.0, |c| c.lcl),
            mr_center: chart.as_ref().map_or(0.0, |c| c.mr_center),
            mr_ucl: chart.as_ref().map_or(0.0, |c| c.mr_ucl),
            beyond: chart.as_ref().map_or(empty, |c| &c.beyond),
            mr_beyond: chart.as_ref().map_or(empty, |c| &c.mr_beyond),
            run_rules: chart.as_ref().map_or(&no_rules, |c| &c.run_rules),
        };
        let out = crate::capability::spc::out_of_spec(values, 98.0, 102.0);
        draw(&SpcSeries {
            dimension: "length",
            values,
            piece_no: &[],
            time_axis: None,
            lower: 98.0,
            upper: 102.0,
            limits: "grade 1".to_owned(),
            out_of_spec: &out,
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
    fn points_out_of_specification_are_boxed() {
        let purple = |img: &image::RgbImage| img.pixels().filter(|p| p.0 == [150, 0, 200]).count();
        let mut values: Vec<f64> = (0..40).map(|i| 100.0 + 0.1 * f64::from(i % 5)).collect();
        let inside = drawn(&values, |s| control_chart_png(s, (900, 600))).expect("drawn");
        assert_eq!(purple(&decoded(&inside)), 0, "all within 98..102: no box");
        values[7] = 102.2;
        let outside = drawn(&values, |s| control_chart_png(s, (900, 600))).expect("drawn");
        assert!(
            purple(&decoded(&outside)) > 40,
            "the piece above USL is boxed"
        );
    }

    #[test]
    fn the_svg_is_xml_with_its_text() {
        let values: Vec<f64> = (0..30).map(|i| 100.0 + 0.07 * f64::from(i % 7)).collect();
        let svg = drawn(&values, |s| control_chart_svg(s, CONTROL_CHART_SIZE)).expect("drawn");
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{svg:.200}"
        );
        assert!(svg.contains("length: individuals and moving range (I-MR), limits grade 1"));
        assert!(svg.contains("font-family=\"DejaVu Sans, sans-serif\""));
        let hist = drawn(&values, |s| histogram_svg(s, HISTOGRAM_SIZE)).expect("drawn");
        assert!(hist.contains("bars: pieces per bin of"), "{hist:.300}");
    }

    #[test]
    fn bins_are_nice_widths_from_the_data_not_the_limits() {
        // 100.00 .. 100.39 in 0.01 steps: IQR 0.195, n 40: 2 × 0.195 / 40^(1/3) = 0.114 → 0.2.
        let values: Vec<f64> = (0..40).map(|i| 100.0 + 0.01 * f64::from(i)).collect();
        let width = bin_width(&values);
        assert!((width - 0.2).abs() < 1e-12, "{width}");
        let (first, counts) = bin(&values, width);
        assert!((first - 100.0).abs() < 1e-9, "{first}");
        assert_eq!(counts.iter().sum::<usize>(), 40);
        assert_eq!(counts.len(), 2);
        assert_eq!(nice_width(0.03), 0.05);
        assert_eq!(nice_width(0.21), 0.25);
    }

    #[test]
    fn the_x_axis_is_labelled_with_piece_numbers() {
        assert_eq!(piece_label(&[41, 42, 47], 3.0), "47");
        assert_eq!(piece_label(&[41, 42, 47], 2.5), "");
        assert_eq!(piece_label(&[41, 42, 47], 4.0), "");
        assert_eq!(piece_label(&[], 4.0), "4");
    }

    #[test]
    fn a_run_on_one_side_gets_the_orange_marker() {
        let orange = |img: &image::RgbImage| img.pixels().filter(|p| p.0 == [240, 140, 0]).count();
        let calm: Vec<f64> = (0..40).map(|i| 100.0 + 0.1 * f64::from(i % 5)).collect();
        let png = drawn(&calm, |s| control_chart_png(s, (900, 600))).expect("drawn");
        assert_eq!(orange(&decoded(&png)), 0, "no rule broken: no marker");
        // Twelve values alternating 100.0 / 100.2, then eight at 100.18 / 100.16: centre
        // 2002.56 / 20 = 100.128: the twelfth (100.2) and the eight after it are above it, a run
        // of nine (rule 4 at its 8th and 9th), none beyond 3σ.
        let mut run: Vec<f64> = (0..12).map(|i| 100.0 + 0.2 * f64::from(i % 2)).collect();
        run.extend((0..8).map(|i| 100.18 - 0.02 * f64::from(i % 2)));
        let chart = individuals_chart(&run).expect("20 values");
        assert!(chart.beyond.is_empty(), "{chart:?}");
        assert_eq!(chart.run_rules.of(RunRule::EightOnOneSide), &[18, 19]);
        let png = drawn(&run, |s| control_chart_png(s, (900, 600))).expect("drawn");
        assert!(
            orange(&decoded(&png)) > 40,
            "the run's last point is marked"
        );
        let svg = drawn(&run, |s| control_chart_svg(s, CONTROL_CHART_SIZE)).expect("drawn");
        assert!(
            svg.contains("rule 4 (8 in a row on one side) 2 points"),
            "the legend counts it: {svg:.300}"
        );
    }

    /// 2026-12-15T06:00:00Z, s since the epoch.
    const T0_S: i64 = 1_797_314_400;

    #[test]
    fn clock_ticks_fall_on_round_clock_times() {
        let labels = |start: i64, end: i64| -> Vec<String> {
            (clock_ticks(start as f64, end as f64, 10).into_iter())
                .map(|t| t.label)
                .collect()
        };
        assert_eq!(
            labels(T0_S, T0_S + 5),
            [
                "06:00:00", "06:00:01", "06:00:02", "06:00:03", "06:00:04", "06:00:05"
            ]
        );
        // 14:03 .. 14:53 (50 min): 5-minute steps from 14:05.
        let start = T0_S + 8 * 3600 + 3 * 60;
        let ticks = labels(start, start + 50 * 60);
        assert_eq!(ticks.first().map(String::as_str), Some("14:05"));
        assert_eq!(ticks.get(1).map(String::as_str), Some("14:10"));
        assert_eq!(ticks.len(), 10, "{ticks:?}");
        // Across midnight the first tick of the new day carries its date.
        let start = T0_S + 17 * 3600 + 30 * 60;
        let ticks = labels(start, start + 3600);
        assert_eq!(
            ticks,
            [
                "23:30",
                "23:40",
                "23:50",
                "12-16 00:00",
                "00:10",
                "00:20",
                "00:30"
            ]
        );
        // Steps of days: the date alone.
        let days = labels(T0_S, T0_S + 30 * 86_400);
        assert!(
            !days.is_empty() && days.iter().all(|d| d.len() == 5 && d.as_bytes()[2] == b'-'),
            "{days:?}"
        );
    }

    #[test]
    fn pauses_break_the_line_where_the_step_is_five_times_the_median() {
        assert_eq!(pauses(&[0.0, 1.0, 2.0, 3.0, 20.0, 21.0, 22.0]), vec![4]);
        assert_eq!(
            pauses(&[0.0, 1.0, 2.0, 6.0]),
            Vec::<usize>::new(),
            "4 s is < 5 × 1 s"
        );
        assert_eq!(pauses(&[0.0, 0.0]), Vec::<usize>::new());
    }

    #[test]
    fn a_time_axis_names_the_clock_and_the_date_and_labels_clock_times() {
        let values: Vec<f64> = (0..12).map(|i| 100.0 + 0.05 * f64::from(i % 4)).collect();
        // Eleven pieces 2 s apart from 06:00:00 UTC, then one 10 minutes later.
        let mut times: Vec<u64> = (0..11).map(|k| (T0_S as u64 + 2 * k) * 1_000_000).collect();
        times.push((T0_S as u64 + 600) * 1_000_000);
        let svg = drawn(&values, |s| {
            let series = SpcSeries {
                time_axis: Some(TimeAxis {
                    time_us: &times,
                    offset_s: 3600,
                    zone: "local time UTC+01",
                }),
                ..s.clone()
            };
            control_chart_svg(&series, CONTROL_CHART_SIZE)
        })
        .expect("drawn");
        assert!(
            svg.contains("time (local time UTC+01), 2026-12-15"),
            "{svg:.300}"
        );
        assert!(svg.contains("07:00"), "the first piece's tick");
        assert!(svg.contains("07:10"), "the last piece's tick");
        // A time axis with a time missing is refused, naming the dimension.
        let err = drawn(&values, |s| {
            let series = SpcSeries {
                time_axis: Some(TimeAxis {
                    time_us: &times[1..],
                    offset_s: 0,
                    zone: "UTC",
                }),
                ..s.clone()
            };
            control_chart_png(&series, CONTROL_CHART_SIZE)
        })
        .expect_err("11 times for 12 values");
        assert!(err.to_string().starts_with("length: "), "{err}");
    }

    #[test]
    fn too_few_values_are_refused_naming_the_dimension() {
        let err = drawn(&[100.0], |s| control_chart_png(s, CONTROL_CHART_SIZE)).expect_err("1");
        assert!(
            err.to_string().starts_with("length: 1 valid values"),
            "{err}"
        );
        let dir = tempfile::tempdir().expect("temp dir");
        assert!(
            drawn(&[], |s| write_spc_plots(
                dir.path(),
                std::slice::from_ref(s)
            ))
            .is_err()
        );
        assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 0);
    }

    #[test]
    fn constant_values_still_draw() {
        let values = [100.0; 6];
        assert!(drawn(&values, |s| control_chart_png(s, CONTROL_CHART_SIZE)).is_ok());
        assert!(drawn(&values, |s| histogram_png(s, HISTOGRAM_SIZE)).is_ok());
    }
}
