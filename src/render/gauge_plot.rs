//! The gauge study's picture: per dimension, the run chart of the master's measurements and
//! their histogram, with the reference value, the ±0.1·T band of the type-1 convention and the
//! mean. Drawn with plotters as PNG and as SVG, its text in the embedded DejaVu Sans of the
//! other pictures (no system font needed), the axes' decimals chosen from their steps.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::render::font_backend::{Drawn, FAMILY, area, svg_area, tick_decimals};

/// One dimension of the study as drawn.
#[derive(Debug, Clone)]
pub struct PlotSeries<'a> {
    /// The dimension's name (`length`, …).
    pub name: &'a str,
    /// The measurements in order, mm.
    pub values: &'a [f64],
    /// The master's size, mm.
    pub reference_mm: f64,
    /// The tolerance width T, mm.
    pub tolerance_mm: f64,
    /// Their mean, mm.
    pub mean_mm: f64,
    /// The chart's title line (the study's figures).
    pub title: String,
}

/// What stops the picture.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Drawing failed.
    #[error("{}: cannot draw the gauge study: {message}", path.display())]
    Draw {
        path: PathBuf,
        /// What plotters said.
        message: String,
    },
    /// Writing the PNG failed.
    #[error("{}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: image::ImageError,
    },
    /// Writing the SVG failed.
    #[error("{}: {source}", path.display())]
    WriteSvg {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Text sizes (plotters' line heights): captions, ticks and axis names.
const CAPTION: u32 = 17;
const TEXT: u32 = 16;

const WIDTH: u32 = 1200;
const ROW_HEIGHT: u32 = 340;

/// The vertical range that shows the data and the ±0.1·T band around the reference.
fn value_range(series: &PlotSeries) -> (f64, f64) {
    let band = 0.1 * series.tolerance_mm;
    let (lo, hi) = series.values.iter().fold(
        (series.reference_mm - band, series.reference_mm + band),
        |(lo, hi), v| (lo.min(*v), hi.max(*v)),
    );
    let pad = (hi - lo).max(1e-3) * 0.1;
    (lo - pad, hi + pad)
}

/// The horizontal lines of both charts: reference (black), ±0.1·T (red), mean (blue).
fn marks(series: &PlotSeries) -> [(f64, RGBColor); 4] {
    let band = 0.1 * series.tolerance_mm;
    [
        (series.reference_mm, BLACK),
        (series.reference_mm - band, RED),
        (series.reference_mm + band, RED),
        (series.mean_mm, BLUE),
    ]
}

fn run_chart<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, series: &PlotSeries) -> Drawn<DB> {
    let (lo, hi) = value_range(series);
    let n = series.values.len() as f64;
    let decimals = tick_decimals(lo..hi, 8);
    let mut chart = ChartBuilder::on(area)
        .caption(&series.title, (FAMILY, CAPTION))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..n + 1.0, lo..hi)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("measurement no.")
        .y_desc(format!("{} / mm", series.name))
        .y_labels(8)
        .y_label_formatter(&|v| format!("{v:.decimals$}"))
        .x_label_formatter(&|v| {
            if (v - v.round()).abs() < 1e-6 {
                format!("{v:.0}")
            } else {
                String::new()
            }
        })
        .label_style((FAMILY, TEXT))
        .axis_desc_style((FAMILY, TEXT))
        .draw()?;
    for (y, color) in marks(series) {
        chart.draw_series(LineSeries::new([(0.0, y), (n + 1.0, y)], color))?;
    }
    let points = || {
        series
            .values
            .iter()
            .enumerate()
            .map(|(i, v)| (i as f64 + 1.0, *v))
    };
    chart.draw_series(LineSeries::new(points(), BLACK.mix(0.5)))?;
    chart.draw_series(points().map(|p| Circle::new(p, 3, BLACK.filled())))?;
    Ok(())
}

fn histogram<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, series: &PlotSeries) -> Drawn<DB> {
    let (lo, hi) = value_range(series);
    // Bins over the data, not over the band, so that the spread shows its shape.
    let bins = ((series.values.len() as f64).sqrt().ceil() as usize).clamp(5, 25);
    let (first, last) = series
        .values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    let (first, width) = if last > first {
        (first, (last - first) / bins as f64)
    } else {
        (series.mean_mm - 1e-3, 2e-3 / bins as f64)
    };
    let mut counts = vec![0usize; bins];
    for v in series.values {
        let k = (((v - first) / width).floor().max(0.0) as usize).min(bins - 1);
        counts[k] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(0) as f64 + 1.0;
    let decimals = tick_decimals(lo..hi, 5);
    let mut chart = ChartBuilder::on(area)
        .caption("master black, +-0.1 T red, mean blue", (FAMILY, CAPTION))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(50)
        .build_cartesian_2d(lo..hi, 0.0..top)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(5)
        .x_desc(format!("{} / mm", series.name))
        .y_desc("count")
        .x_label_formatter(&|v| format!("{v:.decimals$}"))
        .y_label_formatter(&|v| {
            if (v - v.round()).abs() < 1e-6 {
                format!("{v:.0}")
            } else {
                String::new()
            }
        })
        .label_style((FAMILY, TEXT))
        .axis_desc_style((FAMILY, TEXT))
        .draw()?;
    chart.draw_series(counts.iter().enumerate().map(|(k, c)| {
        let x0 = first + k as f64 * width;
        Rectangle::new(
            [(x0, 0.0), (x0 + width, *c as f64)],
            BLACK.mix(0.35).filled(),
        )
    }))?;
    for (x, color) in marks(series) {
        chart.draw_series(LineSeries::new([(x, 0.0), (x, top)], color))?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, series: &[PlotSeries]) -> Drawn<DB> {
    root.fill(&WHITE)?;
    for (row, s) in root
        .split_evenly((series.len().max(1), 1))
        .iter()
        .zip(series)
    {
        let (left, right) = row.split_horizontally(WIDTH * 62 / 100);
        run_chart(&left, s)?;
        histogram(&right, s)?;
    }
    root.present()
}

/// The SVG written beside the PNG `path`: the same name with `.svg`.
pub fn svg_path(path: &Path) -> PathBuf {
    path.with_extension("svg")
}

/// Writes the study's PNG at `path` and the same picture as SVG at [`svg_path`]: one row per
/// dimension, the run chart left, the histogram right.
pub fn write_gauge_plot(path: &Path, series: &[PlotSeries]) -> Result<(), PlotError> {
    let height = ROW_HEIGHT * series.len().max(1) as u32;
    let mut buffer = vec![0u8; (WIDTH * height * 3) as usize];
    let failed = |err: String| PlotError::Draw {
        path: path.to_owned(),
        message: err,
    };
    draw(&area(&mut buffer, (WIDTH, height)), series).map_err(|e| failed(e.to_string()))?;
    let mut svg = String::new();
    draw(&svg_area(&mut svg, (WIDTH, height)), series).map_err(|e| failed(e.to_string()))?;
    let svg_file = svg_path(path);
    std::fs::write(&svg_file, svg).map_err(|source| PlotError::WriteSvg {
        path: svg_file.clone(),
        source,
    })?;
    let image =
        image::RgbImage::from_raw(WIDTH, height, buffer).ok_or_else(|| PlotError::Draw {
            path: path.to_owned(),
            message: "the picture's buffer has the wrong size".into(),
        })?;
    image.save(path).map_err(|source| PlotError::Write {
        path: path.to_owned(),
        source,
    })
}
