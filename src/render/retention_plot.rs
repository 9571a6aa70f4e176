//! The retention plot: error against r (left panel) and the (IR, stereo) Pareto front (right
//! panel), as a PNG a person reads to see what dropping corners did.

use std::path::Path;

use crate::calib::retention::{RetentionReport, Scores, Selection};
use crate::recording::{PngCompression, RecordingError, write_rgb_png};
use crate::render::canvas::Canvas;

const PANEL: (usize, usize) = (440, 360);
const MARGIN: f64 = 48.0;

/// A named line of (r, error) points and its colour.
type Series<'a> = (&'a str, [u8; 3], Vec<(f64, f64)>);

struct Axes {
    origin: (f64, f64),
    x_range: (f64, f64),
    y_range: (f64, f64),
}

impl Axes {
    fn at(&self, x: f64, y: f64) -> (f64, f64) {
        let w = PANEL.0 as f64 - 1.5 * MARGIN;
        let h = PANEL.1 as f64 - 2.0 * MARGIN;
        let tx = (x - self.x_range.0) / (self.x_range.1 - self.x_range.0).max(1e-12);
        let ty = (y - self.y_range.0) / (self.y_range.1 - self.y_range.0).max(1e-12);
        (
            self.origin.0 + MARGIN + tx * w,
            self.origin.1 + PANEL.1 as f64 - MARGIN - ty * h,
        )
    }

    fn frame(&self, canvas: &mut Canvas, x_label: &str, y_label: &str) {
        let grey = [90, 90, 90];
        let corners = [
            self.at(self.x_range.0, self.y_range.0),
            self.at(self.x_range.1, self.y_range.0),
            self.at(self.x_range.1, self.y_range.1),
            self.at(self.x_range.0, self.y_range.1),
        ];
        for k in 0..4 {
            canvas.line(corners[k], corners[(k + 1) % 4], grey);
        }
        let (x0, y0) = corners[0];
        let (x1, y1) = corners[2];
        let white = [230, 230, 230];
        canvas.text(
            x0 as i64,
            y0 as i64 + 6,
            &format!("{:.3}", self.x_range.0),
            white,
            1,
        );
        canvas.text(
            x1 as i64 - 40,
            y0 as i64 + 6,
            &format!("{:.3}", self.x_range.1),
            white,
            1,
        );
        canvas.text((x0 + x1) as i64 / 2 - 20, y0 as i64 + 20, x_label, white, 1);
        canvas.text(
            x0 as i64 - 46,
            y0 as i64 - 8,
            &format!("{:.3}", self.y_range.0),
            white,
            1,
        );
        canvas.text(
            x0 as i64 - 46,
            y1 as i64,
            &format!("{:.3}", self.y_range.1),
            white,
            1,
        );
        canvas.text(x0 as i64, y1 as i64 - 14, y_label, white, 1);
    }
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo.is_finite() && hi.is_finite() {
        let pad = ((hi - lo) * 0.05).max(1e-4);
        (lo - pad, hi + pad)
    } else {
        (0.0, 1.0)
    }
}

fn polyline(canvas: &mut Canvas, axes: &Axes, points: &[(f64, f64)], color: [u8; 3]) {
    for pair in points.windows(2) {
        canvas.line(
            axes.at(pair[0].0, pair[0].1),
            axes.at(pair[1].0, pair[1].1),
            color,
        );
    }
}

fn mark(canvas: &mut Canvas, (x, y): (f64, f64), color: [u8; 3], size: f64) {
    canvas.line((x - size, y - size), (x + size, y + size), color);
    canvas.line((x - size, y + size), (x + size, y - size), color);
}

/// Draws the report's two panels.
pub fn render(report: &RetentionReport) -> (u32, u32, Vec<u8>) {
    let (w, h) = (2 * PANEL.0, PANEL.1 + 40);
    let mut canvas = Canvas {
        width: w,
        height: h,
        rgb: vec![18; w * h * 3],
    };
    let pair = report.scan.iter().all(|p| p.stereo.is_some());
    draw_error_panel(&mut canvas, report, &error_series(report, pair));
    if pair {
        draw_pareto_panel(&mut canvas, report);
    }
    canvas.text(8, PANEL.1 as i64 + 12, &caption(report), [230, 230, 230], 1);
    (w as u32, h as u32, canvas.rgb)
}

/// The error curves against r: the IR camera's, and the pair's when there is one.
fn error_series(report: &RetentionReport, pair: bool) -> Vec<Series<'static>> {
    let scan = &report.scan;
    let mut series = vec![
        (
            "IR kept",
            [120, 160, 255],
            scan.iter().map(|p| (p.r, p.left.kept_px)).collect(),
        ),
        (
            "IR inliers",
            [40, 90, 255],
            scan.iter().map(|p| (p.r, p.left.inliers_px)).collect(),
        ),
    ];
    if pair {
        series.push((
            "stereo kept",
            [255, 170, 120],
            scan.iter()
                .filter_map(|p| p.stereo.map(|st| (p.r, st.kept_px)))
                .collect(),
        ));
        series.push((
            "stereo inliers",
            [255, 90, 40],
            scan.iter()
                .filter_map(|p| p.stereo.map(|st| (p.r, st.inliers_px)))
                .collect(),
        ));
    }
    series
}

/// The left panel: the error curves, their names, and the chosen r as a vertical line.
fn draw_error_panel(canvas: &mut Canvas, report: &RetentionReport, series: &[Series]) {
    let left = Axes {
        origin: (0.0, 0.0),
        x_range: range(report.scan.iter().map(|p| p.r)),
        y_range: range(series.iter().flat_map(|s| s.2.iter().map(|p| p.1))),
    };
    left.frame(canvas, "retention r", "RMS px");
    for (n, (name, color, points)) in series.iter().enumerate() {
        polyline(canvas, &left, points, *color);
        canvas.text(
            MARGIN as i64 + 8,
            MARGIN as i64 + 4 + 12 * n as i64,
            name,
            *color,
            1,
        );
    }
    let (cx, _) = left.at(report.chosen.r, left.y_range.0);
    canvas.line((cx, MARGIN), (cx, PANEL.1 as f64 - MARGIN), [80, 220, 80]);
}

/// The right panel, for pairs: every scanned r as (IR, stereo) error, the scan's Pareto front,
/// NSGA-II's front and the chosen point.
fn draw_pareto_panel(canvas: &mut Canvas, report: &RetentionReport) {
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
    let right = Axes {
        origin: (PANEL.0 as f64, 0.0),
        x_range: range(points.iter().map(|p| p.1)),
        y_range: range(points.iter().map(|p| p.2)),
    };
    right.frame(canvas, "IR error px", "stereo error px");
    for p in &points {
        let (x, y) = right.at(p.1, p.2);
        canvas.put(x as i64, y as i64, [150, 150, 150]);
    }
    let on = |rs: &[f64]| -> Vec<(f64, f64)> {
        points
            .iter()
            .filter(|p| rs.iter().any(|r| (r - p.0).abs() < report.step / 2.0))
            .map(|p| (p.1, p.2))
            .collect()
    };
    let mut scan_front = on(&report.scan_front);
    scan_front.sort_by(|a, b| a.0.total_cmp(&b.0));
    polyline(canvas, &right, &scan_front, [90, 140, 255]);
    for p in on(&report.nsga_front) {
        mark(canvas, right.at(p.0, p.1), [255, 80, 80], 3.0);
    }
    if let Some(st) = &chosen.stereo {
        mark(
            canvas,
            right.at(selected(&chosen.left), selected(st)),
            [80, 220, 80],
            5.0,
        );
    }
    let legend = [
        ("scan front", [90, 140, 255]),
        ("NSGA-II", [255, 80, 80]),
        ("chosen", [80, 220, 80]),
    ];
    for (n, (name, color)) in legend.into_iter().enumerate() {
        canvas.text(
            PANEL.0 as i64 + MARGIN as i64 + 8,
            MARGIN as i64 + 4 + 12 * n as i64,
            name,
            color,
            1,
        );
    }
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
    let (w, h, rgb) = render(report);
    write_rgb_png(path, w, h, &rgb, PngCompression::Balanced)
}
