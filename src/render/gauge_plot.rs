//! The gauge study's picture: per dimension, the run chart of the master's measurements and
//! their histogram, with the reference value, the ±0.1·T band of the type-1 convention and the
//! mean. Drawn with plotters on its bitmap backend; its text goes through the 8 × 8 font of
//! the other pictures, so that no system font is needed.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::render::font_backend::{Area, DrawResult, area};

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
}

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

fn run_chart(area: &Area, series: &PlotSeries) -> DrawResult {
    let (lo, hi) = value_range(series);
    let n = series.values.len() as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(&series.title, ("sans-serif", 9))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..n + 1.0, lo..hi)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("measurement no.")
        .y_desc(format!("{} / mm", series.name))
        .y_label_formatter(&|v| format!("{v:.2}"))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .label_style(("sans-serif", 9))
        .axis_desc_style(("sans-serif", 9))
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

fn histogram(area: &Area, series: &PlotSeries) -> DrawResult {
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
    let mut chart = ChartBuilder::on(area)
        .caption("master black, +-0.1 T red, mean blue", ("sans-serif", 9))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(lo..hi, 0.0..top)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(5)
        .x_desc(format!("{} / mm", series.name))
        .y_desc("count")
        .x_label_formatter(&|v| format!("{v:.2}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(("sans-serif", 9))
        .axis_desc_style(("sans-serif", 9))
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

fn draw(buffer: &mut [u8], height: u32, series: &[PlotSeries]) -> DrawResult {
    let root = area(buffer, (WIDTH, height));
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

/// Writes the study's PNG: one row per dimension, the run chart left, the histogram right.
pub fn write_gauge_plot(path: &Path, series: &[PlotSeries]) -> Result<(), PlotError> {
    let height = ROW_HEIGHT * series.len().max(1) as u32;
    let mut buffer = vec![0u8; (WIDTH * height * 3) as usize];
    draw(&mut buffer, height, series).map_err(|err| PlotError::Draw {
        path: path.to_owned(),
        message: err.to_string(),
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
