//! The profile picture: a profiled tread's thickness at its stations against the nominal band
//! (nominal ± each station's tolerance), failed stations in red, as a PNG for the status page.
//! Drawn with plotters on its bitmap backend, text in the embedded font.

use plotters::prelude::*;

use crate::render::font_backend::{Area, DrawResult, area, encode_png};

const SIZE: (u32, u32) = (720, 400);
const TEXT: u32 = 10;
const BAND: RGBColor = RGBColor(200, 225, 200);
const NOMINAL: RGBColor = RGBColor(40, 120, 40);
const MEASURED: RGBColor = RGBColor(30, 60, 200);
const FAILED: RGBColor = RGBColor(220, 30, 30);

/// One station, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Station {
    /// Offset from the centre line.
    pub offset_mm: f64,
    /// Nominal thickness.
    pub nominal_mm: f64,
    /// ± tolerance.
    pub tolerance_mm: f64,
    /// Measured thickness.
    pub thickness_mm: f64,
    /// Within the tolerance.
    pub pass: bool,
}

/// The picture as PNG, `caption` above, `summary` below; `None` without stations.
pub fn profile_png(caption: &str, stations: &[Station], summary: &str) -> Option<Vec<u8>> {
    if stations.is_empty() {
        return None;
    }
    let mut rgb = vec![255u8; (SIZE.0 * SIZE.1 * 3) as usize];
    // plotters fails only on a backend error or an impossible layout; neither happens on this
    // fixed in-memory picture, and a failed drawing still leaves a readable (blank) one.
    let _ = draw(&area(&mut rgb, SIZE), caption, stations, summary);
    encode_png(SIZE.0, SIZE.1, &rgb).ok()
}

fn draw(root: &Area, caption: &str, stations: &[Station], summary: &str) -> DrawResult {
    root.fill(&WHITE)?;
    let x_lo = stations
        .iter()
        .map(|s| s.offset_mm)
        .fold(f64::INFINITY, f64::min);
    let x_hi = stations
        .iter()
        .map(|s| s.offset_mm)
        .fold(f64::NEG_INFINITY, f64::max);
    let pad = ((x_hi - x_lo) * 0.08).max(5.0);
    let y_hi = stations
        .iter()
        .map(|s| (s.nominal_mm + s.tolerance_mm).max(s.thickness_mm))
        .fold(0.0, f64::max);
    let (plot, foot) = root.split_vertically(SIZE.1 - 24);
    let mut chart = ChartBuilder::on(&plot)
        .caption(caption, ("sans-serif", TEXT))
        .margin(14)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(x_lo - pad..x_hi + pad, 0.0..y_hi * 1.15 + 0.5)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(232, 232, 232))
        .x_desc("offset from the centre line / mm")
        .y_desc("thickness / mm")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.1}"))
        .label_style(("sans-serif", TEXT))
        .axis_desc_style(("sans-serif", TEXT))
        .draw()?;
    let band: Vec<(f64, f64)> = stations
        .iter()
        .map(|s| (s.offset_mm, s.nominal_mm + s.tolerance_mm))
        .chain(
            stations
                .iter()
                .rev()
                .map(|s| (s.offset_mm, s.nominal_mm - s.tolerance_mm)),
        )
        .collect();
    chart.draw_series(std::iter::once(Polygon::new(band, BAND.filled())))?;
    chart.draw_series(LineSeries::new(
        stations.iter().map(|s| (s.offset_mm, s.nominal_mm)),
        NOMINAL.stroke_width(2),
    ))?;
    chart.draw_series(LineSeries::new(
        stations.iter().map(|s| (s.offset_mm, s.thickness_mm)),
        MEASURED.stroke_width(2),
    ))?;
    chart.draw_series(stations.iter().map(|s| {
        let color = if s.pass { MEASURED } else { FAILED };
        Circle::new((s.offset_mm, s.thickness_mm), 5, color.filled())
    }))?;
    foot.draw(&Text::new(
        summary.to_owned(),
        (70, 4),
        ("sans-serif", TEXT).into_font().color(&BLACK),
    ))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PNG of the picture's size, with the failed station's red drawn and none without one.
    #[test]
    fn a_failed_station_is_drawn_red() {
        let station = |offset_mm, thickness_mm, pass| Station {
            offset_mm,
            nominal_mm: 16.0,
            tolerance_mm: 0.6,
            thickness_mm,
            pass,
        };
        let red = |stations: &[Station]| {
            let png = profile_png("c", stations, "s").expect("a picture");
            let image = image::load_from_memory(&png).expect("a PNG").to_rgb8();
            assert_eq!(image.dimensions(), SIZE);
            image.pixels().filter(|p| p.0 == [220, 30, 30]).count()
        };
        assert_eq!(
            red(&[station(-35.0, 16.1, true), station(35.0, 16.2, true)]),
            0
        );
        assert!(red(&[station(-35.0, 16.1, true), station(35.0, 15.0, false)]) > 20);
        assert!(profile_png("c", &[], "s").is_none());
    }
}
