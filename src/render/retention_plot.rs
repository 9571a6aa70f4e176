//! The retention plot: error against r (left panel) and the (IR, stereo) Pareto front (right
//! panel), as a PNG a person reads to see what dropping corners did. Drawn with plotters on
//! its bitmap backend, text in the 8 × 8 font.

use std::path::Path;

use plotters::prelude::*;

use crate::calib::retention::{RetentionReport, Scores, Selection};
use crate::recording::{PngCompression, RecordingError, write_rgb_png};
use crate::render::font_backend::{Area, DrawResult, area};

/// One panel's size in pixels; the picture is two panels side by side over a caption line.
const PANEL: (u32, u32) = (540, 420);
const LEGEND: u32 = 40;
const CAPTION: u32 = 26;
const SIZE: (u32, u32) = (2 * PANEL.0, PANEL.1 + LEGEND + CAPTION);
const TEXT: u32 = 9;

const CHOSEN: RGBColor = RGBColor(0, 150, 0);
const SCAN_FRONT: RGBColor = RGBColor(40, 90, 230);
const NSGA: RGBColor = RGBColor(220, 40, 40);
const SCANNED: RGBColor = RGBColor(150, 150, 150);

/// A named line of (r, error) points and its colour.
type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

fn range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo.is_finite() && hi.is_finite() {
        let pad = ((hi - lo) * 0.05).max(1e-4);
        lo - pad..hi + pad
    } else {
        0.0..1.0
    }
}

/// Draws the report's two panels: (width, height, row-major RGB).
pub fn render(report: &RetentionReport) -> (u32, u32, Vec<u8>) {
    let mut rgb = vec![255u8; (SIZE.0 * SIZE.1 * 3) as usize];
    // plotters' errors are its backend's (file I/O, a buffer of the wrong size) and layout on
    // a too-small area: none occurs on this fixed-size in-memory picture. `write_plot` reports
    // one all the same.
    let _ = draw(&mut rgb, report);
    (SIZE.0, SIZE.1, rgb)
}

fn draw(rgb: &mut [u8], report: &RetentionReport) -> DrawResult {
    let root = area(rgb, SIZE);
    root.fill(&WHITE)?;
    let (panels, caption_area) = root.split_vertically(PANEL.1 + LEGEND);
    let (left, right) = panels.split_horizontally(PANEL.0);
    let pair = report.scan.iter().all(|p| p.stereo.is_some());
    let series = error_series(report, pair);
    let (left, left_legend) = left.split_vertically(PANEL.1);
    draw_error_panel(&left, report, &series)?;
    let mut entries: Vec<(String, RGBColor)> = series
        .iter()
        .map(|(name, color, _)| ((*name).to_owned(), *color))
        .collect();
    entries.push((format!("chosen r = {:.2}", report.chosen.r), CHOSEN));
    legend(&left_legend, &entries)?;
    if pair {
        let (right, right_legend) = right.split_vertically(PANEL.1);
        draw_pareto_panel(&right, report)?;
        let entries = [
            ("scanned r", SCANNED),
            ("scan front", SCAN_FRONT),
            ("NSGA-II front (x)", NSGA),
            ("chosen (X)", CHOSEN),
        ];
        legend(&right_legend, &entries.map(|(n, c)| (n.to_owned(), c)))?;
    } else {
        right.draw(&Text::new(
            "one camera: no (IR, stereo) front",
            (40, 40),
            ("sans-serif", TEXT).into_font().color(&BLACK),
        ))?;
    }
    caption_area.draw(&Text::new(
        caption(report),
        (10, 10),
        ("sans-serif", TEXT).into_font().color(&BLACK),
    ))?;
    root.present()
}

/// The error curves against r: the IR camera's, and the pair's when there is one.
fn error_series(report: &RetentionReport, pair: bool) -> Vec<Series<'static>> {
    let scan = &report.scan;
    let mut series = vec![
        (
            "IR kept",
            RGBColor(120, 160, 255),
            scan.iter().map(|p| (p.r, p.left.kept_px)).collect(),
        ),
        (
            "IR inliers",
            RGBColor(20, 60, 220),
            scan.iter().map(|p| (p.r, p.left.inliers_px)).collect(),
        ),
    ];
    if pair {
        series.push((
            "stereo kept",
            RGBColor(255, 160, 100),
            scan.iter()
                .filter_map(|p| p.stereo.map(|st| (p.r, st.kept_px)))
                .collect(),
        ));
        series.push((
            "stereo inliers",
            RGBColor(220, 70, 20),
            scan.iter()
                .filter_map(|p| p.stereo.map(|st| (p.r, st.inliers_px)))
                .collect(),
        ));
    }
    series
}

/// The left panel: the error curves, their names, and the chosen r as a vertical line.
fn draw_error_panel(panel: &Area, report: &RetentionReport, series: &[Series]) -> DrawResult {
    let y_range = range(series.iter().flat_map(|s| s.2.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(panel)
        .caption(
            "RMS reprojection error against retention r",
            ("sans-serif", TEXT),
        )
        .margin(14)
        .x_label_area_size(36)
        .y_label_area_size(72)
        .build_cartesian_2d(range(report.scan.iter().map(|p| p.r)), y_range.clone())?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(232, 232, 232))
        .x_desc("retention r")
        .y_desc("RMS / px")
        .x_label_formatter(&|v| format!("{v:.2}"))
        .y_label_formatter(&|v| format!("{v:.3}"))
        .label_style(("sans-serif", TEXT))
        .axis_desc_style(("sans-serif", TEXT))
        .draw()?;
    for (_, color, points) in series {
        let color = *color;
        chart.draw_series(LineSeries::new(
            points.iter().copied(),
            color.stroke_width(2),
        ))?;
    }
    let r = report.chosen.r;
    chart.draw_series(LineSeries::new(
        [(r, y_range.start), (r, y_range.end)],
        CHOSEN.stroke_width(2),
    ))?;
    Ok(())
}

/// A legend under a panel: a colour swatch and a name per entry, three to a row.
fn legend(strip: &Area, entries: &[(String, RGBColor)]) -> DrawResult {
    for (k, (name, color)) in entries.iter().enumerate() {
        let (x, y) = (60 + 150 * (k % 3) as i32, 4 + 16 * (k / 3) as i32);
        strip.draw(&Rectangle::new(
            [(x, y + 2), (x + 18, y + 5)],
            color.filled(),
        ))?;
        strip.draw(&Text::new(
            name.clone(),
            (x + 24, y),
            ("sans-serif", TEXT).into_font().color(&BLACK),
        ))?;
    }
    Ok(())
}

/// The right panel, for pairs: every scanned r as (IR, stereo) error, the scan's Pareto front,
/// NSGA-II's front and the chosen point.
fn draw_pareto_panel(panel: &Area, report: &RetentionReport) -> DrawResult {
    let chosen = &report.chosen;
    let selected = |s: &Scores| match report.selection {
        Selection::Inliers => s.inliers_px,
        Selection::Kept => s.kept_px,
    };
    let points: Vec<(f64, f64, f64)> = report
        .scan
        .iter()
        .filter_map(|p| p.stereo.map(|st| (p.r, selected(&p.left), selected(&st))))
        .collect();
    let mut chart = ChartBuilder::on(panel)
        .caption(
            "(IR, stereo) error of every scanned r",
            ("sans-serif", TEXT),
        )
        .margin(14)
        .x_label_area_size(36)
        .y_label_area_size(72)
        .build_cartesian_2d(
            range(points.iter().map(|p| p.1)),
            range(points.iter().map(|p| p.2)),
        )?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(232, 232, 232))
        .x_desc("IR error / px")
        .y_desc("stereo error / px")
        .x_label_formatter(&|v| format!("{v:.4}"))
        .y_label_formatter(&|v| format!("{v:.4}"))
        .label_style(("sans-serif", TEXT))
        .axis_desc_style(("sans-serif", TEXT))
        .draw()?;
    chart.draw_series(
        points
            .iter()
            .map(|p| Circle::new((p.1, p.2), 2, SCANNED.filled())),
    )?;
    let on = |rs: &[f64]| -> Vec<(f64, f64)> {
        points
            .iter()
            .filter(|p| rs.iter().any(|r| (r - p.0).abs() < report.step / 2.0))
            .map(|p| (p.1, p.2))
            .collect()
    };
    let mut scan_front = on(&report.scan_front);
    scan_front.sort_by(|a, b| a.0.total_cmp(&b.0));
    chart.draw_series(LineSeries::new(scan_front, SCAN_FRONT.stroke_width(2)))?;
    chart.draw_series(
        on(&report.nsga_front)
            .into_iter()
            .map(|p| Cross::new(p, 4, NSGA)),
    )?;
    if let Some(st) = &chosen.stereo {
        let at = (selected(&chosen.left), selected(st));
        chart.draw_series([Cross::new(at, 7, CHOSEN.stroke_width(2))])?;
    }
    Ok(())
}

/// The line under both panels: the r chosen, by which figure, and what it dropped.
fn caption(report: &RetentionReport) -> String {
    format!(
        "chosen r = {:.2} by {} RMS ({} dropped); kept-corner RMS always falls as corners go",
        report.chosen.r,
        match report.selection {
            Selection::Inliers => "inlier",
            Selection::Kept => "kept-corner",
        },
        report.chosen.dropped
    )
}

/// Renders the plot and writes it as a PNG.
pub fn write_plot(path: &Path, report: &RetentionReport) -> Result<(), RecordingError> {
    let mut rgb = vec![255u8; (SIZE.0 * SIZE.1 * 3) as usize];
    draw(&mut rgb, report).map_err(|e| RecordingError::Write {
        path: path.to_owned(),
        message: format!("cannot draw the retention plot: {e}"),
    })?;
    write_rgb_png(path, SIZE.0, SIZE.1, &rgb, PngCompression::Balanced)
}
